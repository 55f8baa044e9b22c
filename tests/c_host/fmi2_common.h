/* What the test suite's minimal FMI 2.0 C hosts share (fmi2_host.c, fmi2_catenaries.c): the
 * FMI 2.0 types and function pointer types they call through, a logger that prints warnings and
 * errors to stderr, the callbacks, and dlsym that exits when a function is missing. */
#ifndef PANTOCAT_FMI2_COMMON_H
#define PANTOCAT_FMI2_COMMON_H

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status;
typedef void (*logger_t)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    logger_t logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*inst_t)(const char *, int, const char *, const char *,
                                const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*setup_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                              fmi2Real);
typedef fmi2Status (*mode_t_)(fmi2Component);
typedef fmi2Status (*real_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*step_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

static void logger(void *env, const char *name, fmi2Status st, const char *cat,
                   const char *msg, ...) {
    (void)env; (void)cat;
    if (st > 1) {
        va_list ap;
        va_start(ap, msg);
        fprintf(stderr, "[%s] status %d: ", name, st);
        vfprintf(stderr, msg, ap);
        fprintf(stderr, "\n");
        va_end(ap);
    }
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "missing %s: %s\n", name, dlerror()); _exit(3); }
    return f;
}

#endif
