/* Reading a file of the FMU's resources/ folder: the fmuResourceLocation URI the importer
 * gave fmi2Instantiate (file:///dir, file:/dir, file://localhost/dir, percent-encoded) made
 * a path (FMI 3's resourcePath is a path already, taken as it is), and the file read whole. */
#include <ctype.h>
#include <stdio.h>
#include <string.h>

#include "resources.h"

static int hex_digit(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static int resource_path(Instance *inst, const char *what, const char *name, char *out, size_t size)
{
    const char *p = inst->resource_location;
    size_t n = 0;
    if (!p[0]) {
        log_error(inst, "the importer gave no resource location: cannot read the %s %s", what, name);
        return 0;
    }
    const int uri = strncmp(p, "file:", 5) == 0;   /* FMI 2: a URI; FMI 3: a plain path */
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file://", 7) == 0) p += 7;
    else if (strncmp(p, "file:", 5) == 0) p += 5;
#ifdef _WIN32
    if (p[0] == '/' && isalpha((unsigned char)p[1]) && p[2] == ':') p++;
#endif
    for (; *p && n + 1 < size; p++) {
        if (uri && *p == '%' && hex_digit(p[1]) >= 0 && hex_digit(p[2]) >= 0) {
            out[n++] = (char)(16 * hex_digit(p[1]) + hex_digit(p[2]));
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    if (n > 0 && out[n - 1] != '/' && n + 1 < size) out[n++] = '/';
    if (n + strlen(name) + 1 > size) {
        log_error(inst, "the %s path is too long: %s%s", what, inst->resource_location, name);
        return 0;
    }
    strcpy(out + n, name);
    return 1;
}

char *read_resource(Instance *inst, const char *what, const char *name, size_t *size)
{
    char path[sizeof inst->resource_location + 256];
    char *bytes;
    long length;
    FILE *f;
    if (!name[0] || strlen(name) >= 256 || strstr(name, "..") || name[0] == '/' || name[0] == '\\') {
        log_error(inst, "the %s '%s' must be a file name inside the FMU's resources/ folder", what, name);
        return NULL;
    }
    if (!resource_path(inst, what, name, path, sizeof path)) return NULL;
    f = fopen(path, "rb");
    if (!f) {
        log_error(inst, "cannot open the %s %s (looked for %s)", what, name, path);
        return NULL;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (length = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        log_error(inst, "cannot read the %s %s", what, name);
        return NULL;
    }
    bytes = (char *)model_alloc(inst, (size_t)length + 1, 1);
    if (!bytes) {
        fclose(f);
        log_error(inst, "%s %s: out of memory for %ld bytes", what, name, length);
        return NULL;
    }
    if (fread(bytes, 1, (size_t)length, f) != (size_t)length) {
        fclose(f);
        model_free(inst, bytes);
        log_error(inst, "cannot read the %s %s", what, name);
        return NULL;
    }
    fclose(f);
    bytes[length] = '\0';
    *size = (size_t)length;
    return bytes;
}
