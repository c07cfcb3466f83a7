/* Loading an FMU's shared library in a C driver: open it (dlopen; LoadLibrary when compiled
 * with mingw-w64) and look up its functions, each failure said in one line on stderr.  Header
 * only, included by the drivers of tests/c/ and bench/:
 *
 *   void *lib = fmu_binary_open(path);                  NULL: the line says why
 *   fmi2DoStepTYPE *step;
 *   if (!FMU_BINARY_LOAD(lib, step, "fmi2DoStep")) ...  0: the line names the function
 *   fmu_binary_close(lib);
 */
#ifndef VSPHS_FMU_BINARY_H
#define VSPHS_FMU_BINARY_H

#include <stdio.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif

static inline void *fmu_binary_open(const char *path) {
#ifdef _WIN32
    void *lib = (void *)LoadLibraryA(path);
    if (!lib) fprintf(stderr, "cannot load %s (error %lu)\n", path, (unsigned long)GetLastError());
#else
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) fprintf(stderr, "cannot load %s: %s\n", path, dlerror());
#endif
    return lib;
}

static inline void *fmu_binary_symbol(void *lib, const char *name) {
#ifdef _WIN32
    FARPROC f = GetProcAddress((HMODULE)lib, name);
    void *p = NULL;
    if (f) memcpy(&p, &f, sizeof p);
#else
    void *p = dlsym(lib, name);
#endif
    if (!p) fprintf(stderr, "function %s not exported\n", name);
    return p;
}

static inline void fmu_binary_close(void *lib) {
#ifdef _WIN32
    FreeLibrary((HMODULE)lib);
#else
    dlclose(lib);
#endif
}

/* Store function `name` of `lib` into the function pointer `dst` (copied bytewise: ISO C has
 * no cast from an object pointer to a function pointer); 1 if found, else 0. */
#define FMU_BINARY_LOAD(lib, dst, name)                                                      \
    fmu_binary_store_(fmu_binary_symbol((lib), (name)), &(dst), sizeof(dst))

static inline int fmu_binary_store_(void *p, void *dst, size_t size) {
    if (!p || size != sizeof p) return 0;
    memcpy(dst, &p, size);
    return 1;
}

#endif
