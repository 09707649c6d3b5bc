/* Bringing the Python runtime up in any host, for both launchers.
 *
 * Included by launcher_shared.c only (the layer launcher.c and launcher3.c share), which is compiled into each
 * FMU binary; the functions are static (each binary has its own copy, exports nothing of this). See launcher.c's
 * header for the steps. The state kept here (`py`, `python_thread_state`) is per binary: every FMU's binary
 * checks whether the process already has Python before it starts one, so there is never a second interpreter.
 */
#ifndef QUADCOSIM_PYTHON_RUNTIME_H
#define QUADCOSIM_PYTHON_RUNTIME_H

#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <wchar.h>

#include "launcher_shared.h" /* MESSAGE_SIZE, PATH_SIZE, PYTHONFMU_FILE */

#define RUNTIME_RECORD "python_runtime.txt"
#define LIBPYTHON_VARIABLE "QUADCOSIM_LIBPYTHON"

/* ---- the CPython API the launcher calls (stable since 3.2; resolved at run time, no Python.h) ----- */
typedef struct {
    int (*IsInitialized)(void);
    void (*InitializeEx)(int);
    void *(*SaveThread)(void);
    const char *(*GetVersion)(void);
    void (*SetPythonHome)(const wchar_t *);
    wchar_t *(*DecodeLocale)(const char *, size_t *);
} PythonApi;

static PythonApi py;
static void *python_thread_state; /* the launcher's interpreter's main thread state, kept for ever */

typedef struct {
    char python_version[32];
    char libpython[PATH_SIZE];
    char libpython_soname[256];
    char python_home[PATH_SIZE];
} RuntimeRecord;

static void copy_value(char *dst, size_t size, const char *src) {
    size_t n = strcspn(src, "\r\n");
    if (n >= size) n = size - 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

static int read_record(const char *resources, RuntimeRecord *rec, char *why, size_t why_size) {
    char path[PATH_SIZE + 64], line[PATH_SIZE + 64];
    FILE *f;
    memset(rec, 0, sizeof *rec);
    snprintf(path, sizeof path, "%s/%s", resources, RUNTIME_RECORD);
    f = fopen(path, "r");
    if (f == NULL) {
        snprintf(why, why_size, "cannot read %s (written by `quadcosim build`)", path);
        return 0;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        char *eq = strchr(line, '=');
        if (line[0] == '#' || eq == NULL) continue;
        *eq = '\0';
        if (strcmp(line, "python_version") == 0) copy_value(rec->python_version, sizeof rec->python_version, eq + 1);
        else if (strcmp(line, "libpython") == 0) copy_value(rec->libpython, sizeof rec->libpython, eq + 1);
        else if (strcmp(line, "libpython_soname") == 0)
            copy_value(rec->libpython_soname, sizeof rec->libpython_soname, eq + 1);
        else if (strcmp(line, "python_home") == 0) copy_value(rec->python_home, sizeof rec->python_home, eq + 1);
    }
    fclose(f);
    return 1;
}

static int hex_digit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The resources directory from FMI 2.0's fmuResourceLocation (file:///a/b, file:/a/b or file://localhost/a/b,
 * percent-decoded) or FMI 3.0's resourcePath (a native path, maybe with a trailing '/', taken as it is):
 * /a/b without the trailing '/'. */
static int resource_directory(const char *location, char *out, size_t size) {
    const char *p = location;
    size_t n = 0;
    int uri = 0;
    if (location == NULL) return 0;
    if (strncmp(p, "file:", 5) == 0) {
        uri = 1;
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            p = strchr(p, '/'); /* skip the authority (empty or localhost) */
            if (p == NULL) return 0;
        }
    }
    if (*p != '/') return 0;
    for (; *p != '\0' && n + 1 < size; p++) {
        if (uri && p[0] == '%' && hex_digit(p[1]) >= 0 && hex_digit(p[2]) >= 0) {
            out[n++] = (char)(hex_digit(p[1]) * 16 + hex_digit(p[2]));
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    out[n] = '\0';
    while (n > 1 && out[n - 1] == '/') out[--n] = '\0';
    return 1;
}

static void *python_symbol(void *lib, const char *name) {
    void *f = lib ? dlsym(lib, name) : NULL;
    return f ? f : dlsym(RTLD_DEFAULT, name);
}

static int resolve_python_api(void *lib) {
    py.IsInitialized = (int (*)(void))python_symbol(lib, "Py_IsInitialized");
    py.InitializeEx = (void (*)(int))python_symbol(lib, "Py_InitializeEx");
    py.SaveThread = (void *(*)(void))python_symbol(lib, "PyEval_SaveThread");
    py.GetVersion = (const char *(*)(void))python_symbol(lib, "Py_GetVersion");
    py.SetPythonHome = (void (*)(const wchar_t *))python_symbol(lib, "Py_SetPythonHome");
    py.DecodeLocale = (wchar_t * (*)(const char *, size_t *)) python_symbol(lib, "Py_DecodeLocale");
    return py.IsInitialized && py.InitializeEx && py.SaveThread && py.GetVersion;
}

static void *open_global(const char *path, char *tried, size_t tried_size) {
    void *lib = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
    if (lib == NULL) {
        size_t used = strlen(tried);
        const char *error = dlerror();
        snprintf(tried + used, tried_size - used, "%s%s", used ? "; " : "", error ? error : path);
    }
    return lib;
}

static int directory_exists(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* The directory of this library (pythonfmu's library is beside it). */
static int own_directory(char *out, size_t size) {
    Dl_info info;
    char *slash;
    if (dladdr((void *)&own_directory, &info) == 0 || info.dli_fname == NULL) return 0;
    snprintf(out, size, "%s", info.dli_fname);
    slash = strrchr(out, '/');
    if (slash == NULL) return 0;
    *slash = '\0';
    return 1;
}

/* pythonfmu's library beside this one, loaded privately; `dir` receives its directory. NULL with the reason in
 * `why`. */
static void *open_pythonfmu(char *dir, size_t dir_size, char *why, size_t why_size) {
    char path[PATH_SIZE + 64];
    void *lib;
    if (!own_directory(dir, dir_size)) {
        snprintf(why, why_size, "cannot find the directory of the FMU's binary (dladdr failed)");
        return NULL;
    }
    snprintf(path, sizeof path, "%s/%s", dir, PYTHONFMU_FILE);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        const char *error = dlerror();
        snprintf(why, why_size, "cannot load pythonfmu's library: %s", error ? error : path);
    }
    return lib;
}

/* Steps 1-3 of launcher.c's header: Python in the process, initialised, the GIL released. `resources` is the
 * FMU's resources directory; a version mismatch is passed to `warn`. Returns 0 with the reason in `why`. */
static int bring_up_python(const char *resources, void (*warn)(void *, const char *), void *warn_context, char *why,
                           size_t why_size) {
    char tried[3 * MESSAGE_SIZE / 4] = "";
    RuntimeRecord rec;
    void *lib = NULL;
    int recorded_library = 0;
    const char *override = getenv(LIBPYTHON_VARIABLE);

    if (!read_record(resources, &rec, why, why_size)) return 0;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) { /* no Python in the process: load libpython */
        if (override != NULL && override[0] != '\0') {
            lib = open_global(override, tried, sizeof tried);
        } else {
            if (rec.libpython[0] != '\0') {
                lib = open_global(rec.libpython, tried, sizeof tried);
                recorded_library = lib != NULL;
            }
            if (lib == NULL && rec.libpython_soname[0] != '\0') lib = open_global(rec.libpython_soname, tried, sizeof tried);
        }
        if (lib == NULL) {
            if (override != NULL && override[0] != '\0')
                snprintf(why, why_size,
                         "cannot load the Python runtime named by %s=%s (%s). Point %s at a CPython %s shared "
                         "library (libpython%s.so), or unset it to use the one recorded in %s/%s",
                         LIBPYTHON_VARIABLE, override, tried, LIBPYTHON_VARIABLE, rec.python_version,
                         rec.python_version, resources, RUNTIME_RECORD);
            else
                snprintf(why, why_size,
                         "cannot load the Python runtime this FMU was built with: tried %s%s%s (%s). Install "
                         "CPython %s with its shared library, or set %s to the path of a libpython%s.so",
                         rec.libpython[0] ? rec.libpython : "", rec.libpython[0] ? " and " : "",
                         rec.libpython_soname[0] ? rec.libpython_soname : "(no soname recorded)", tried,
                         rec.python_version, LIBPYTHON_VARIABLE, rec.python_version);
            return 0;
        }
    }
    if (!resolve_python_api(lib)) {
        snprintf(why, why_size, "the Python runtime in the process lacks Py_InitializeEx, PyEval_SaveThread, "
                                "or Py_GetVersion: not a CPython 3 shared library");
        return 0;
    }
    if (rec.python_version[0] != '\0') {
        const char *version = py.GetVersion();
        size_t n = strlen(rec.python_version);
        if (strncmp(version, rec.python_version, n) != 0 || (version[n] != '.' && version[n] != ' ')) {
            char text[256];
            snprintf(text, sizeof text, "this FMU was built with Python %s and runs on Python %.40s: it may not work",
                     rec.python_version, version);
            warn(warn_context, text);
        }
    }
    if (!py.IsInitialized()) { /* a host without Python, or one that only loaded libpython */
        if (recorded_library && getenv("PYTHONHOME") == NULL && py.SetPythonHome && py.DecodeLocale &&
            directory_exists(rec.python_home)) {
            static wchar_t *home; /* Python keeps the pointer */
            home = py.DecodeLocale(rec.python_home, NULL);
            if (home != NULL) py.SetPythonHome(home);
        }
        py.InitializeEx(0);
        if (!py.IsInitialized()) {
            snprintf(why, why_size, "Py_InitializeEx did not initialise Python");
            return 0;
        }
        python_thread_state = py.SaveThread(); /* release the GIL: any thread may call the FMU */
    }
    return 1;
}

#endif
