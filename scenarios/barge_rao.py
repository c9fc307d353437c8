"""The roll RAO of the reference hull, a box barge, computed with Capytaine 3.0 (boundary elements,
linear potential flow) and written as ``sea-state-5-barge/resources/roll_rao.csv``.

Run from anywhere: ``python scenarios/barge_rao.py`` (needs ``pip install -e ".[rao]"``; about a
minute on one core). The CSV is committed, so nobody needs Capytaine to run the scenario;
``tests/test_rao_table.py`` recomputes it where Capytaine is installed and compares.

The hull (``BARGE``): a box 30 m long, 10 m wide, 3 m draft in deep sea water (rho 1025 kg/m^3,
g 9.81 m/s^2 as Capytaine's default), floating freely at its displacement (922.5 t), centre of mass
on the centreline amidships at KG = 3.278 m (GM = KB + BM - KG = 1.5 + 2.778 - 3.278 = 1.000 m),
roll radius of gyration 0.4 B = 4.0 m, yaw radius of gyration 0.25 L = 7.5 m. Its degrees of freedom
are sway, roll and yaw about the centre of mass (port-starboard symmetry decouples them from surge,
heave and pitch). Potential flow alone overpredicts roll at resonance (roll damping is mostly
viscous: bilge vortices, skin friction), so a viscous roll damping of ``VISCOUS_ZETA`` = 5 % of
critical is added: B44_visc = 2 zeta sqrt((I44 + A44(wn)) C44) at the undamped natural frequency wn
(added inertia A44 included). The mesh is 1 m panels (7 per wavelength at the highest frequency,
3 rad/s) with a lid on the waterplane that removes the irregular frequencies (the first near 2 rad/s
for this box).

Time convention: Capytaine's complex amplitudes are X with x(t) = Re(X e^{-i w t}); the table's
phase is that of A cos(w t + phase), so phase = -arg(X). Headings are Capytaine's wave_direction
in degrees (0: waves travelling along +x, from astern; 90 beam seas; 180 head seas).
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from rockiso.models.rao_table import RaoTable, format_rao_csv  # noqa: E402

RHO = 1025.0  # kg/m^3
G = 9.81  # m/s^2, Capytaine's default gravity
BARGE = dict(length=30.0, beam=10.0, draft=3.0, gm=1.0, roll_gyration=4.0, yaw_gyration=7.5)
VISCOUS_ZETA = 0.05
RESOLUTION = (20, 6, 2)  # panels along x, y, z: 1.5 m x 1.67 m x 1.5 m
HEADINGS = (90.0, 120.0, 150.0, 180.0)  # deg
# 0.1 to 3 rad/s (sea-state-5's omega band ends at 3), finer around the roll resonance (about
# 0.68 rad/s: 0.025 rad/s) than in the tails (0.05 and 0.063 rad/s; rockiso.models.rao_table.MAX_GAP
# allows 0.1 wp = 0.065 rad/s inside the sea's band, which starts at 0.39 rad/s for Tp 9.7 s)
OMEGA = np.round(np.concatenate([np.arange(0.1, 0.3999, 0.05), np.arange(0.40, 1.0999, 0.025),
                                 np.linspace(1.10, 3.0, 31)]), 6)
OUT = HERE / "sea-state-5-barge" / "resources" / "roll_rao.csv"


def hydrostatic_properties(b: dict = BARGE) -> dict:
    """Mass, KG, C44 = rho g V GM and I44 of the box (closed forms)."""
    L, B, T = b["length"], b["beam"], b["draft"]
    volume = L * B * T
    mass = RHO * volume
    kb, bm = T / 2.0, B * B / (12.0 * T)
    kg = kb + bm - b["gm"]
    return dict(volume=volume, mass=mass, kb=kb, bm=bm, kg=kg, z_g=kg - T,
                c44=RHO * G * volume * b["gm"], i44=mass * b["roll_gyration"] ** 2,
                i66=mass * b["yaw_gyration"] ** 2)


def compute(omega=OMEGA, headings=HEADINGS, b: dict = BARGE, zeta=VISCOUS_ZETA, log=print) -> dict:
    """Capytaine's radiation/diffraction of the barge and the roll RAO with viscous damping.

    Returns a dict: ``table`` (RaoTable), ``omega_n`` (undamped natural roll frequency with the
    added inertia at it), ``a44_n``, ``c44`` (Capytaine's hydrostatic roll stiffness), the closed
    forms of :func:`hydrostatic_properties` and ``seconds``."""
    import capytaine as cpt
    import xarray as xr

    t0 = time.perf_counter()
    props = hydrostatic_properties(b)
    L, B, T = b["length"], b["beam"], b["draft"]
    cog = (0.0, 0.0, props["z_g"])
    mesh = cpt.mesh_parallelepiped(size=(L, B, T), center=(0.0, 0.0, -T / 2.0), resolution=RESOLUTION,
                                   missing_sides={"top"}, reflection_symmetry=True)
    body = cpt.FloatingBody(mesh=mesh, lid_mesh=mesh.generate_lid(),
                            dofs=cpt.rigid_body_dofs(rotation_center=cog, only=["Sway", "Roll", "Yaw"]),
                            center_of_mass=cog, mass=props["mass"])
    dofs = list(body.dofs)
    # Capytaine's own hydrostatic roll stiffness is reported beside the closed form; the RAO uses the
    # closed form rho g V GM, exact for a box, so that the hull has the GM stated.
    capy_c44 = float(body.compute_hydrostatic_stiffness(rho=RHO, g=G).sel(influenced_dof="Roll",
                                                                          radiating_dof="Roll"))
    test = xr.Dataset({"omega": np.asarray(omega, dtype=float),
                       "wave_direction": np.radians(np.asarray(headings, dtype=float)),
                       "radiating_dof": dofs, "rho": [RHO], "g": [G], "water_depth": [np.inf]})
    solver = cpt.BEMSolver()
    ds = solver.fill_dataset(test, body, hydrostatics=False, progress_bar=False)
    ds = ds.squeeze(drop=True) if "rho" in ds.dims else ds
    n = len(dofs)
    i_roll = dofs.index("Roll")
    mass = np.diag([props["mass"], props["i44"], props["i66"]])
    c44 = props["c44"]
    c = np.zeros((n, n))
    c[i_roll, i_roll] = c44  # sway and yaw have no restoring; a box has no roll-yaw coupling
    a = ds["added_mass"].sel(influenced_dof=dofs, radiating_dof=dofs).transpose("omega", "influenced_dof", "radiating_dof").values
    bd = ds["radiation_damping"].sel(influenced_dof=dofs, radiating_dof=dofs).transpose("omega", "influenced_dof", "radiating_dof").values
    f = ds["excitation_force"].sel(influenced_dof=dofs).transpose("omega", "wave_direction", "influenced_dof").values
    w = np.asarray(ds["omega"].values, dtype=float)
    # undamped natural roll frequency, added inertia included: w^2 (I44 + A44(w)) = C44
    a44 = a[:, i_roll, i_roll]
    g_fn = w * w * (props["i44"] + a44) - c44
    k = int(np.argmax(g_fn > 0.0))
    wn = float(w[k - 1] - g_fn[k - 1] * (w[k] - w[k - 1]) / (g_fn[k] - g_fn[k - 1]))
    a44_n = float(np.interp(wn, w, a44))
    b44_visc = 2.0 * zeta * math.sqrt((props["i44"] + a44_n) * c44)
    dissipation = np.zeros((n, n))
    dissipation[i_roll, i_roll] = b44_visc
    rao = np.empty((len(headings), len(w)), dtype=complex)
    for i, wi in enumerate(w):
        h = -wi * wi * (mass + a[i]) - 1j * wi * (bd[i] + dissipation) + c
        x = np.linalg.solve(h, f[i].T)  # (dof, heading)
        rao[:, i] = np.conj(x[i_roll])  # e^{-iwt} amplitudes -> A cos(wt + phase): phase = -arg X
    table = RaoTable.from_complex(w, headings, rao, source=str(OUT.name))
    seconds = time.perf_counter() - t0
    log(f"barge: {mesh.nb_faces} panels + lid, {len(w)} frequencies x {len(headings)} headings in "
        f"{seconds:.0f} s; C44 = {c44:.6g} N m/rad (Capytaine's hydrostatics: {capy_c44:.6g}); undamped "
        f"natural roll {wn:.4f} rad/s (T = {2 * math.pi / wn:.3f} s) with A44 = {a44_n:.4g} kg m^2")
    return dict(props, table=table, omega_n=wn, a44_n=a44_n, capytaine_c44=capy_c44,
                b44_visc=b44_visc, seconds=seconds, capytaine=cpt.__version__)


def comments(result: dict) -> list[str]:
    b = BARGE
    return [
        "Roll RAO of the rockiso reference box barge, computed by scenarios/barge_rao.py with "
        f"Capytaine {result['capytaine']}",
        f"hull: box L = {b['length']:g} m, B = {b['beam']:g} m, draft T = {b['draft']:g} m, "
        f"mass {result['mass'] / 1000:.1f} t (rho {RHO:g} kg/m3), KG {result['kg']:.3f} m, "
        f"GM {b['gm']:g} m, roll gyration {b['roll_gyration']:g} m, yaw gyration {b['yaw_gyration']:g} m",
        f"dofs sway, roll, yaw about the centre of mass; viscous roll damping {VISCOUS_ZETA:g} of critical "
        f"(B44 = {result['b44_visc']:.6g} N m s/rad)",
        f"undamped natural roll frequency {result['omega_n']:.6f} rad/s (A44 = {result['a44_n']:.6g} kg m2, "
        f"C44 = {result['c44']:.6g} N m/rad)",
        "roll = A cos(w t + phase) per metre of wave amplitude at the origin; heading 90 beam seas, "
        "180 head seas",
    ]


def main() -> int:
    result = compute()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(format_rao_csv(result["table"], comments(result)))
    print(f"wrote {OUT.relative_to(HERE.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
