/* Steps a controller FMU's binary on its own, for callgrind to count the instructions of
 * one control step (cycle_runner/paper/timing.py builds and runs it).
 *
 *   step_driver BINARY.so GUID ASSIGNMENTS STEPS H
 *
 * ASSIGNMENTS is a text file of lines "R vr value" or "I vr value" (parameters before
 * initialisation, inputs held over the steps). The driver instantiates the FMU, sets them,
 * initialises, makes one warm-up doStep, then STEPS doSteps of H seconds: callgrind's
 * --toggle-collect=fmi2DoStep counts those calls (the warm-up one included, hence
 * STEPS + 1 calls in the count). Exit code 0 on success, 1 on any FMI error.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *Component;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*free_memory)(void *);
    void (*step_finished)(void *, int);
    void *env;
} Callbacks;
typedef Component (*InstantiateFn)(const char *, int, const char *, const char *,
                                   const Callbacks *, int, int);
typedef int (*SetRealFn)(Component, const unsigned *, size_t, const double *);
typedef int (*SetIntFn)(Component, const unsigned *, size_t, const int *);
typedef int (*SetupFn)(Component, int, double, double, int, double);
typedef int (*ModeFn)(Component);
typedef int (*DoStepFn)(Component, double, double, int);
typedef void (*FreeFn)(Component);

static void logger(void *env, const char *name, int status, const char *category,
                   const char *message, ...)
{
    va_list ap;
    (void)env; (void)category;
    va_start(ap, message);
    fprintf(stderr, "%s [%d]: ", name, status);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void *symbol(void *lib, const char *name)
{
    void *p = dlsym(lib, name);
    if (p == NULL) {
        fprintf(stderr, "step_driver: %s not found\n", name);
        exit(1);
    }
    return p;
}

int main(int argc, char **argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: step_driver BINARY.so GUID ASSIGNMENTS STEPS H\n");
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW);
    if (lib == NULL) {
        fprintf(stderr, "step_driver: %s\n", dlerror());
        return 1;
    }
    InstantiateFn instantiate = (InstantiateFn)symbol(lib, "fmi2Instantiate");
    SetRealFn set_real = (SetRealFn)symbol(lib, "fmi2SetReal");
    SetIntFn set_int = (SetIntFn)symbol(lib, "fmi2SetInteger");
    SetupFn setup = (SetupFn)symbol(lib, "fmi2SetupExperiment");
    ModeFn enter = (ModeFn)symbol(lib, "fmi2EnterInitializationMode");
    ModeFn leave = (ModeFn)symbol(lib, "fmi2ExitInitializationMode");
    DoStepFn do_step = (DoStepFn)symbol(lib, "fmi2DoStep");
    FreeFn free_instance = (FreeFn)symbol(lib, "fmi2FreeInstance");
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    Component c = instantiate("controller", 1, argv[2], "", &cb, 0, 0);
    if (c == NULL)
        return 1;
    FILE *f = fopen(argv[3], "r");
    if (f == NULL)
        return 1;
    char kind;
    unsigned vr;
    double value;
    int status = 0;
    while (fscanf(f, " %c %u %lf", &kind, &vr, &value) == 3) {
        if (kind == 'R') {
            status |= set_real(c, &vr, 1, &value);
        } else {
            int iv = (int)value;
            status |= set_int(c, &vr, 1, &iv);
        }
    }
    fclose(f);
    const long steps = atol(argv[4]);
    const double h = atof(argv[5]);
    status |= setup(c, 0, 0.0, 0.0, 0, 0.0);
    status |= enter(c);
    status |= leave(c);
    for (long k = 0; k <= steps && status == 0; ++k)
        status |= do_step(c, k * h, h, 1);
    free_instance(c);
    return status == 0 ? 0 : 1;
}
