/* A small FMI 2.0 co-simulation host, the same source for Linux and Windows: loads the
 * controller and plant libraries (dlopen / LoadLibrary), sets the parameters a case file
 * gives, steps the controller and the plant in a Gauss-Seidel loop and prints, per step,
 * the plant's q and dq and the controller's tau as the bits of each double (hex), so two
 * platforms' runs compare exactly.
 *
 * usage: host CASE_FILE CONTROLLER_LIBRARY PLANT_LIBRARY STEPS STEP_SIZE_BITS
 * CASE_FILE lines:  g c|p GUID            the FMU's GUID
 *                   n NDOF
 *                   m c|p q|dq|tau VR     first value reference of a joint vector
 *                   s c|p r|i|b VR BITS   set a Real (bits of the double, hex), Integer, Boolean
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(Library lib, const char *name) { return (void *)GetProcAddress(lib, name); }
#else
#include <dlfcn.h>
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(Library lib, const char *name) { return dlsym(lib, name); }
#endif

#define MAX_NDOF 16
#define MAX_SETS 2048

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2Component c;
    char guid[128];
    unsigned int vr_q, vr_dq, vr_tau;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fprintf(stderr, "\n");
}

static void die(const char *what, const char *detail)
{
    fprintf(stderr, "host: %s %s\n", what, detail ? detail : "");
    exit(1);
}

static void *need(Library lib, const char *name)
{
    void *f = symbol(lib, name);
    if (!f) die("missing function", name);
    return f;
}

static void load(Fmu *f, const char *path)
{
    Library lib = open_library(path);
    if (!lib) die("cannot load", path);
    f->instantiate = (fmi2InstantiateTYPE *)need(lib, "fmi2Instantiate");
    f->setup = (fmi2SetupExperimentTYPE *)need(lib, "fmi2SetupExperiment");
    f->enter_init = (fmi2EnterInitializationModeTYPE *)need(lib, "fmi2EnterInitializationMode");
    f->exit_init = (fmi2ExitInitializationModeTYPE *)need(lib, "fmi2ExitInitializationMode");
    f->set_real = (fmi2SetRealTYPE *)need(lib, "fmi2SetReal");
    f->get_real = (fmi2GetRealTYPE *)need(lib, "fmi2GetReal");
    f->set_integer = (fmi2SetIntegerTYPE *)need(lib, "fmi2SetInteger");
    f->set_boolean = (fmi2SetBooleanTYPE *)need(lib, "fmi2SetBoolean");
    f->do_step = (fmi2DoStepTYPE *)need(lib, "fmi2DoStep");
    f->terminate = (fmi2TerminateTYPE *)need(lib, "fmi2Terminate");
    f->free_instance = (fmi2FreeInstanceTYPE *)need(lib, "fmi2FreeInstance");
}

static double from_bits(const char *hex)
{
    uint64_t u = strtoull(hex, NULL, 16);
    double x;
    memcpy(&x, &u, sizeof x);
    return x;
}

static void print_bits(const double *v, int n)
{
    int i;
    for (i = 0; i < n; i++) {
        uint64_t u;
        memcpy(&u, &v[i], sizeof u);
        printf(" %016" PRIx64, u);
    }
}

static void check(fmi2Status s, const char *what)
{
    if (s > fmi2Warning) die("call failed:", what);
}

int main(int argc, char **argv)
{
    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    Fmu fmu[2]; /* 0 controller, 1 plant */
    char line[512], who[8], kind[8], a[128];
    unsigned int set_vr[MAX_SETS];
    char set_type[MAX_SETS], set_who[MAX_SETS];
    char set_value[MAX_SETS][24];
    int nsets = 0, ndof = 0, steps, k, i, j;
    double h, q[MAX_NDOF], dq[MAX_NDOF], tau[MAX_NDOF];
    fmi2ValueReference vq[2][MAX_NDOF], vdq[2][MAX_NDOF], vtau[2][MAX_NDOF];
    FILE *in;

    if (argc != 6) die("usage: host CASE CONTROLLER PLANT STEPS STEP_BITS", NULL);
    memset(fmu, 0, sizeof fmu);
    in = fopen(argv[1], "r");
    if (!in) die("cannot open", argv[1]);
    while (fgets(line, sizeof line, in)) {
        if (line[0] == 'g' && sscanf(line, "g %7s %127s", who, a) == 2)
            strcpy(fmu[who[0] == 'p'].guid, a);
        else if (line[0] == 'n')
            ndof = atoi(line + 2);
        else if (line[0] == 'm' && sscanf(line, "m %7s %7s %127s", who, kind, a) == 3) {
            Fmu *f = &fmu[who[0] == 'p'];
            unsigned int vr = (unsigned int)strtoul(a, NULL, 10);
            if (!strcmp(kind, "q")) f->vr_q = vr;
            else if (!strcmp(kind, "dq")) f->vr_dq = vr;
            else f->vr_tau = vr;
        } else if (line[0] == 's') {
            if (nsets == MAX_SETS) die("too many settings", NULL);
            if (sscanf(line, "s %7s %7s %127s %23s", who, kind, a, set_value[nsets]) != 4)
                die("bad line:", line);
            set_who[nsets] = who[0];
            set_type[nsets] = kind[0];
            set_vr[nsets] = (unsigned int)strtoul(a, NULL, 10);
            nsets++;
        }
    }
    fclose(in);
    if (ndof < 1 || ndof > MAX_NDOF) die("bad NDOF", NULL);
    steps = atoi(argv[4]);
    h = from_bits(argv[5]);
    load(&fmu[0], argv[2]);
    load(&fmu[1], argv[3]);
    for (j = 0; j < 2; j++) {
        Fmu *f = &fmu[j];
        f->c = f->instantiate(j ? "plant" : "controller", fmi2CoSimulation, f->guid, "", &callbacks,
                              fmi2False, fmi2False);
        if (!f->c) die("instantiate failed", j ? "plant" : "controller");
        for (i = 0; i < ndof; i++) {
            vq[j][i] = f->vr_q + (unsigned int)i;
            vdq[j][i] = f->vr_dq + (unsigned int)i;
            vtau[j][i] = f->vr_tau + (unsigned int)i;
        }
        check(f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "setup");
        check(f->enter_init(f->c), "enter initialization");
        for (k = 0; k < nsets; k++) {
            fmi2ValueReference vr = set_vr[k];
            if ((set_who[k] == 'p') != j) continue;
            if (set_type[k] == 'r') {
                double x = from_bits(set_value[k]);
                check(f->set_real(f->c, &vr, 1, &x), "set real");
            } else if (set_type[k] == 'i') {
                fmi2Integer x = atoi(set_value[k]);
                check(f->set_integer(f->c, &vr, 1, &x), "set integer");
            } else {
                fmi2Boolean x = atoi(set_value[k]) ? fmi2True : fmi2False;
                check(f->set_boolean(f->c, &vr, 1, &x), "set boolean");
            }
        }
    }
    /* initialise the plant, hand its start pose to the controller, initialise that */
    check(fmu[1].exit_init(fmu[1].c), "plant exit initialization");
    check(fmu[1].get_real(fmu[1].c, vq[1], (size_t)ndof, q), "get q");
    check(fmu[1].get_real(fmu[1].c, vdq[1], (size_t)ndof, dq), "get dq");
    check(fmu[0].set_real(fmu[0].c, vq[0], (size_t)ndof, q), "set q");
    check(fmu[0].set_real(fmu[0].c, vdq[0], (size_t)ndof, dq), "set dq");
    check(fmu[0].exit_init(fmu[0].c), "controller exit initialization");
    for (k = 0; k < steps; k++) {
        const double t = k * h;
        check(fmu[0].set_real(fmu[0].c, vq[0], (size_t)ndof, q), "set q");
        check(fmu[0].set_real(fmu[0].c, vdq[0], (size_t)ndof, dq), "set dq");
        check(fmu[0].do_step(fmu[0].c, t, h, fmi2True), "controller step");
        check(fmu[0].get_real(fmu[0].c, vtau[0], (size_t)ndof, tau), "get tau");
        check(fmu[1].set_real(fmu[1].c, vtau[1], (size_t)ndof, tau), "set tau");
        check(fmu[1].do_step(fmu[1].c, t, h, fmi2True), "plant step");
        check(fmu[1].get_real(fmu[1].c, vq[1], (size_t)ndof, q), "get q");
        check(fmu[1].get_real(fmu[1].c, vdq[1], (size_t)ndof, dq), "get dq");
        printf("%d", k + 1);
        print_bits(q, ndof);
        print_bits(dq, ndof);
        print_bits(tau, ndof);
        printf("\n");
    }
    for (j = 0; j < 2; j++) {
        fmu[j].terminate(fmu[j].c);
        fmu[j].free_instance(fmu[j].c);
    }
    return 0;
}
