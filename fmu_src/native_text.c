/* The native loader's text and path helpers: text buffers that grow (no message, list of tried
 * interpreters or PATH is cut at a fixed size), RFC 8089 file URIs, paths, and the path under
 * which a folder whose path holds "%20" reaches pythonfmu. */
#include "native_loader.h"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ------------------------------------------------------------------------------ text buffers */
char *format_text(const char *fmt, va_list ap) {
    va_list again;
    va_copy(again, ap);
    int n = vsnprintf(NULL, 0, fmt, ap);
    char *text = n >= 0 ? malloc((size_t)n + 1) : NULL;
    if (text) vsnprintf(text, (size_t)n + 1, fmt, again);
    va_end(again);
    return text;
}

void append(Buffer *b, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    char *piece = format_text(fmt, ap);
    va_end(ap);
    size_t n = piece ? strlen(piece) : 0;
    if (piece && b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 256;
        while (cap < b->len + n + 1) cap *= 2;
        char *grown = realloc(b->text, cap);
        if (grown) {
            b->text = grown;
            b->cap = cap;
        } else {
            free(piece);
            piece = NULL;
        }
    }
    if (!piece) { /* out of memory: say that something is missing, in the room there is */
        b->lost = 1;
        if (b->text && b->cap - b->len > 3) {
            memcpy(b->text + b->len, "...", 4);
            b->len += 3;
        }
        return;
    }
    memcpy(b->text + b->len, piece, n + 1);
    b->len += n;
    free(piece);
}

const char *text_of(const Buffer *b) { return b->text ? b->text : (b->lost ? "(out of memory)" : ""); }

void buffer_free(Buffer *b) {
    free(b->text);
    b->text = NULL;
    b->len = b->cap = 0;
}

/* ------------------------------------------------------------------------------------ paths */
static int hexval(int ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* The plain path of a file URI (RFC 8089: file:///p, file://localhost/p, file:/p) with every
 * percent-escape decoded (`decode`); a bare absolute path is taken as it is. 0 on success, else
 * *why. */
int uri_to_path(const char *uri, char *out, size_t size, const char **why, int decode) {
    const char *p;
    if (strncmp(uri, "file://localhost/", 17) == 0) p = uri + 16;
    else if (strncmp(uri, "file:///", 8) == 0) p = uri + 7;
    else if (strncmp(uri, "file://", 7) == 0) {
        *why = "names a remote host (only file:///, file://localhost/ and file:/ are local)";
        return -1;
    } else if (strncmp(uri, "file:/", 6) == 0) p = uri + 5;
    else if (uri[0] == '/') p = uri, decode = 0;
    else {
        *why = "is not a file: URI";
        return -1;
    }
    size_t n = 0;
    /* '?' and '#' are taken literally: a resource location has no query or fragment, and hosts that
     * do not escape their paths at all then still work */
    for (; *p; p++) {
        int ch = (unsigned char)*p;
        if (decode && ch == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
            ch = hexval(p[1]) * 16 + hexval(p[2]);
            p += 2;
            if (ch == 0) {
                *why = "contains %00";
                return -1;
            }
        }
        /* a '%' not followed by two hex digits is kept, for the same reason */
        if (n + 1 >= size) {
            *why = "is too long";
            return -1;
        }
        out[n++] = (char)ch;
    }
    while (n > 1 && out[n - 1] == '/') n--; /* .../resources/ names the same folder */
    out[n] = 0;
    return 0;
}

void dirname_of(const char *path, char *out, size_t size) {
    snprintf(out, size, "%s", path);
    char *slash = strrchr(out, '/');
    if (slash && slash != out) *slash = 0;
    else if (slash) slash[1] = 0;
}

int is_dir(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

int is_file(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* The folder of this library (binaries/linux64 of the unpacked FMU). */
void self_dir(char *out, size_t size) {
    Dl_info info;
    if (dladdr((void *)self_dir, &info) && info.dli_fname) {
        char real[PATH_MAX];
        dirname_of(realpath(info.dli_fname, real) ? real : info.dli_fname, out, size);
    } else {
        snprintf(out, size, ".");
    }
}

/* ------------------------------------------------------------- a "%20" path for pythonfmu */
/* pythonfmu turns every "%20" of the path it is given into a space: a path that really contains
 * "%20" is handed over as /proc/self/fd/<fd>/resources, <fd> a descriptor of the unpacked FMU's
 * folder (O_PATH) that the instance holds and fmi2FreeInstance closes. Nothing is written
 * anywhere: no temporary folder (an earlier link in /tmp was left behind for good, and a link in
 * a $TMPDIR whose own path holds "%20" would not help), nothing to remove after a crash. */
int pythonfmu_path(const char *resources, char *out, size_t size, int *root_fd, Buffer *err) {
    *root_fd = -1;
    if (!strstr(resources, "%20")) {
        snprintf(out, size, "%s", resources);
        return 0;
    }
    char root[PATH_MAX];
    dirname_of(resources, root, sizeof root);
    int fd = open(root, O_PATH | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) {
        append(err, "%s: %s", root, strerror(errno));
        return -1;
    }
    snprintf(out, size, "/proc/self/fd/%d/resources", fd);
    if (!is_dir(out)) {
        append(err, "the resource path %s holds \"%%20\", which pythonfmu would read as a space; it is "
               "passed on as %s, which needs /proc (not mounted here?)", resources, out);
        close(fd);
        return -1;
    }
    *root_fd = fd;
    return 0;
}

/* Whether the resources are this FMU's own: the builder writes "<model> <GUID>" into
 * resources/rockiso_guid.txt (rockiso.build). Another FMU's resources would run its slave under
 * this FMU's value references. 0 if they are, else -1 with why filled in. */
int own_resources(const char *resources, char *why, size_t why_size) {
    char path[PATH_MAX], text[256] = {0};
    if (snprintf(path, sizeof path, "%s/rockiso_guid.txt", resources) >= (int)sizeof path) {
        snprintf(why, why_size, "the resource folder's path %s is too long", resources);
        return -1;
    }
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(why, why_size, "the resource folder %s is not this %s FMU's: it holds no rockiso_guid.txt", resources, MODEL);
        return -1;
    }
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    while (n && (text[n - 1] == '\n' || text[n - 1] == '\r')) text[--n] = 0;
    const char *space = strchr(text, ' ');
    if (!space || strcmp(space + 1, ROCKISO_GUID) != 0 || (size_t)(space - text) != strlen(MODEL) ||
        strncmp(text, MODEL, strlen(MODEL)) != 0) {
        snprintf(why, why_size, "the resource folder %s is not this %s FMU's (GUID %s): it holds the resources of %.200s",
                 resources, MODEL, ROCKISO_GUID, text);
        return -1;
    }
    return 0;
}
