"""A small Capytaine dataset of a box barge, saved as NetCDF: the fixture ``capytaine_barge.nc`` of
``rockiso run --rao FILE.nc`` (tests/test_case.py).

Run from anywhere: ``python tests/data/capytaine_barge.py`` (needs ``pip install -e ".[rao]"``; about
half a minute). The hull is the reference barge of ``scenarios/barge_rao.py`` (30 m x 10 m x 3 m, GM
1 m, roll radius of gyration 4 m) on a coarse mesh (3 m panels), with Capytaine's own inertia matrix
and hydrostatic stiffness and a viscous roll damping of 5 % of critical stored as the dataset's
``dissipation`` matrix, which rockiso passes to Capytaine's ``post_pro.rao``. The dataset is what a
naval architect saves with ``capytaine.export_dataset(path, dataset)``.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "capytaine_barge.nc"
RHO, G = 1025.0, 9.81
LENGTH, BEAM, DRAFT, GM, ROLL_GYRATION = 30.0, 10.0, 3.0, 1.0, 4.0
VISCOUS_ZETA = 0.05
OMEGA = np.round(np.arange(0.1, 3.0001, 0.05), 6)
HEADINGS = (90.0, 135.0)


def dataset():
    import capytaine as cpt
    import xarray as xr

    mass = RHO * LENGTH * BEAM * DRAFT
    kg = DRAFT / 2 + BEAM ** 2 / (12 * DRAFT) - GM
    cog = (0.0, 0.0, kg - DRAFT)
    mesh = cpt.mesh_parallelepiped(size=(LENGTH, BEAM, DRAFT), center=(0.0, 0.0, -DRAFT / 2),
                                   resolution=(10, 4, 2), missing_sides={"top"}, reflection_symmetry=True)
    body = cpt.FloatingBody(mesh=mesh, lid_mesh=mesh.generate_lid(),
                            dofs=cpt.rigid_body_dofs(rotation_center=cog, only=["Sway", "Roll"]),
                            center_of_mass=cog, mass=mass)
    inertia = body.compute_rigid_body_inertia(rho=RHO)
    inertia.loc[{"influenced_dof": "Roll", "radiating_dof": "Roll"}] = mass * ROLL_GYRATION ** 2
    body.inertia_matrix = inertia
    body.hydrostatic_stiffness = body.compute_hydrostatic_stiffness(rho=RHO, g=G)
    test = xr.Dataset({"omega": OMEGA, "wave_direction": np.radians(HEADINGS),
                       "radiating_dof": list(body.dofs), "rho": [RHO], "g": [G], "water_depth": [np.inf]})
    ds = cpt.BEMSolver().fill_dataset(test, body, hydrostatics=True, progress_bar=False)
    ds = ds.squeeze(drop=False)
    # viscous roll damping: 5 % of critical at the undamped natural frequency (added inertia included)
    i44 = float(ds["inertia_matrix"].sel(influenced_dof="Roll", radiating_dof="Roll"))
    c44 = float(ds["hydrostatic_stiffness"].sel(influenced_dof="Roll", radiating_dof="Roll"))
    a44 = ds["added_mass"].sel(influenced_dof="Roll", radiating_dof="Roll").values
    f = OMEGA ** 2 * (i44 + a44) - c44
    k = int(np.argmax(f > 0))
    wn = OMEGA[k - 1] - f[k - 1] * (OMEGA[k] - OMEGA[k - 1]) / (f[k] - f[k - 1])
    a44n = float(np.interp(wn, OMEGA, a44))
    dissipation = xr.zeros_like(ds["inertia_matrix"])
    dissipation.loc[{"influenced_dof": "Roll", "radiating_dof": "Roll"}] = \
        2 * VISCOUS_ZETA * math.sqrt((i44 + a44n) * c44)
    ds["dissipation"] = dissipation
    ds.attrs["rockiso_natural_roll_omega"] = float(wn)
    ds.attrs["rockiso_a44_natural"] = a44n
    return ds


def main() -> int:
    import capytaine as cpt

    cpt.export_dataset(str(OUT), dataset())
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
