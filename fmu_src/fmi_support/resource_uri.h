/* resource_uri.h -- fmuResourceLocation (a file URI) to a local path; see resource_uri.c. */
#ifndef RINGPACK_RESOURCE_URI_H
#define RINGPACK_RESOURCE_URI_H

#include <stddef.h>

/* Decode the file URI `uri` into the absolute path `out` (`size` bytes).  1 on success; 0 with
 * one line in `why` (`why_size` bytes) naming what is wrong with the URI. */
int resource_path(const char *uri, char *out, size_t size, char *why, size_t why_size);

#endif
