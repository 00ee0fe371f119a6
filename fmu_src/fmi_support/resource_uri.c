/*
 * resource_uri.c -- fmi2Instantiate's fmuResourceLocation (a file URI) to a local directory path.
 *
 * FMI 2.0 (section 2.1.6) passes the FMU's resources directory as a URI of RFC 3986 with the
 * "file" scheme.  Forms in use, all accepted (RFC 8089, appendix E for the short and the
 * localhost forms):
 *
 *     file:///abs/path        empty authority            (fmpy, FMI Library, libcosim, ...)
 *     file:/abs/path          no authority               (what RFC 8089 calls the minimal form)
 *     file://localhost/abs    the local host named       (FMI 2.0 lists it as well)
 *
 * The scheme and "localhost" are matched without regard to case.  Percent escapes (%XX, any
 * case) are decoded, so `%20` is a space and `%C3%A9` an e acute; raw bytes of UTF-8 (an IRI,
 * RFC 3987, what some hosts pass unencoded) are taken as they are.  The decoded path must be
 * valid UTF-8 (Python, which runs the slave, keeps paths as text), contain no NUL, and fit in
 * PATH_MAX.  Refused, with a message naming what is wrong: a NULL or empty location, another
 * scheme, a remote host, a relative path, a query or fragment (`?`, `#`: in a path they must
 * be written %3F, %23), a malformed escape, a control character.
 *
 * No file system access here: the caller checks that the directory exists.
 */
#include "resource_uri.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

static int refuse(char *why, size_t why_size, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, why_size, fmt, ap);
    va_end(ap);
    return 0;
}

static int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    c = (char)tolower((unsigned char)c);
    return c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
}

/* Length of the UTF-8 sequence at s (1..4), or 0 if it is not a valid one (overlong forms,
 * surrogates and code points above U+10FFFF are invalid, as Python's strict decoder has it). */
static size_t utf8_sequence(const unsigned char *s) {
    unsigned c = s[0];
    if (c < 0x80) return 1;
    size_t n = c >= 0xF0 ? 4 : c >= 0xE0 ? 3 : c >= 0xC2 ? 2 : 0;
    if (n == 0 || c > 0xF4) return 0;
    for (size_t k = 1; k < n; k++)
        if ((s[k] & 0xC0) != 0x80) return 0;
    if (n == 3 && ((c == 0xE0 && s[1] < 0xA0) || (c == 0xED && s[1] >= 0xA0))) return 0;
    if (n == 4 && ((c == 0xF0 && s[1] < 0x90) || (c == 0xF4 && s[1] >= 0x90))) return 0;
    return n;
}

int resource_path(const char *uri, char *out, size_t size, char *why, size_t why_size) {
    if (!uri) return refuse(why, why_size, "fmuResourceLocation is NULL (FMI 2.0 needs a file URI of the "
                            "FMU's resources directory, e.g. file:///path/to/resources)");
    if (!*uri) return refuse(why, why_size, "fmuResourceLocation is empty (FMI 2.0 needs a file URI of the "
                             "FMU's resources directory, e.g. file:///path/to/resources)");
    if (strncasecmp(uri, "file:", 5) != 0)
        return refuse(why, why_size, "fmuResourceLocation '%.300s' is not a file: URI (expected "
                      "file:///path, file:/path or file://localhost/path)", uri);
    const char *p = uri + 5;
    if (p[0] == '/' && p[1] == '/') {              /* an authority: empty or localhost */
        const char *host = p + 2, *end = host + strcspn(host, "/?#");
        size_t n = (size_t)(end - host);
        if (n != 0 && !(n == 9 && strncasecmp(host, "localhost", 9) == 0))
            return refuse(why, why_size, "fmuResourceLocation '%.300s' names the host '%.*s': only local "
                          "files can be resources (file:///path or file://localhost/path)", uri,
                          (int)(n > 200 ? 200 : n), host);
        p = end;
    }
    if (*p != '/')
        return refuse(why, why_size, "fmuResourceLocation '%.300s' does not hold an absolute path "
                      "(file:///path, file:/path or file://localhost/path)", uri);
    size_t n = 0;
    for (const char *q = p; *q; q++) {
        unsigned char c = (unsigned char)*q;
        if (c == '?' || c == '#')
            return refuse(why, why_size, "fmuResourceLocation '%.300s' has a %s ('%c' at position %d; a "
                          "file name with it is written %s)", uri, c == '?' ? "query" : "fragment", c,
                          (int)(q - uri), c == '?' ? "%3F" : "%23");
        if (c < 0x20 || c == 0x7F)
            return refuse(why, why_size, "fmuResourceLocation has the control character 0x%02x at "
                          "position %d", c, (int)(q - uri));
        if (c == '%') {
            int hi = q[1] ? hex_value(q[1]) : -1, lo = hi >= 0 && q[2] ? hex_value(q[2]) : -1;
            if (hi < 0 || lo < 0)
                return refuse(why, why_size, "fmuResourceLocation '%.300s' has a malformed percent escape "
                              "at position %d (expected %%XX with two hex digits)", uri, (int)(q - uri));
            c = (unsigned char)(hi * 16 + lo);
            if (c == 0)
                return refuse(why, why_size, "fmuResourceLocation '%.300s' encodes a NUL byte (%%00) at "
                              "position %d", uri, (int)(q - uri));
            q += 2;
        }
        if (n + 1 >= size)
            return refuse(why, why_size, "fmuResourceLocation is longer than the longest path (%zu bytes)",
                          size - 1);
        out[n++] = (char)c;
    }
    out[n] = '\0';
    for (size_t k = 0; k < n;) {
        size_t m = utf8_sequence((const unsigned char *)out + k);
        if (m == 0)
            return refuse(why, why_size, "fmuResourceLocation '%.300s' decodes to a path that is not UTF-8 "
                          "(byte 0x%02x at byte %zu of the path)", uri, (unsigned char)out[k], k);
        k += m;
    }
    return 1;
}
