/* The envelope of rockiso's FMU state bytes (fmu_src/fmu_state.py's format): magic, version, model,
 * GUID, payload length, CRC-32. Checked here, before pythonfmu sees the bytes; the payload is
 * checked by the slave when the state is set. */
#include "native_loader.h"

#include <stdio.h>
#include <string.h>

static uint32_t crc32_of(const unsigned char *p, size_t n) { /* zlib's CRC-32, bitwise */
    uint32_t crc = 0xffffffffu;
    while (n--) {
        crc ^= *p++;
        for (int k = 0; k < 8; k++) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static uint32_t le32(const unsigned char *p) { return p[0] | p[1] << 8 | p[2] << 16 | (uint32_t)p[3] << 24; }

/* The envelope of fmu_src/fmu_state.py's format: magic, version, model, GUID, length, CRC-32. The
 * payload is checked by the slave when the state is set. NULL if acceptable, else why not. */
const char *check_envelope(const unsigned char *b, size_t n, char *why, size_t why_size) {
    size_t magic = sizeof STATE_MAGIC; /* with its NUL */
    if (n < magic + 2 || memcmp(b, STATE_MAGIC, magic) != 0) return "they are not a rockiso FMU state (no RKSTATE header)";
    unsigned version = b[magic] | b[magic + 1] << 8;
    if (version != STATE_VERSION) {
        snprintf(why, why_size, "they are a rockiso state of format version %u; this FMU reads version %d", version, STATE_VERSION);
        return why;
    }
    size_t at = magic + 2;
    const unsigned char *model = NULL, *guid = NULL;
    size_t model_len = 0, guid_len = 0;
    for (int field = 0; field < 2; field++) {
        if (at >= n || at + 1 + b[at] > n) return "they are truncated (in the header)";
        if (field == 0) { model_len = b[at]; model = b + at + 1; }
        else { guid_len = b[at]; guid = b + at + 1; }
        at += 1 + b[at];
    }
    if (model_len != strlen(MODEL) || memcmp(model, MODEL, model_len) != 0) {
        snprintf(why, why_size, "they are a state of FMU %.*s, not of %s", (int)model_len, (const char *)model, MODEL);
        return why;
    }
    if (guid_len != strlen(ROCKISO_GUID) || memcmp(guid, ROCKISO_GUID, guid_len) != 0) {
        snprintf(why, why_size, "they are a state of another build of %s (GUID %.*s; this one is %s)", MODEL,
                 (int)guid_len, (const char *)guid, ROCKISO_GUID);
        return why;
    }
    if (at + 4 > n) return "they are truncated (in the header)";
    size_t payload = le32(b + at);
    if (payload > n || n - at - 4 - 4 != payload) {
        snprintf(why, why_size, "they are %zu bytes, the header announces %zu", n, at + 4 + payload + 4);
        return why;
    }
    if (crc32_of(b, n - 4) != le32(b + n - 4)) return "their CRC-32 does not match: they were altered or damaged";
    return NULL;
}
