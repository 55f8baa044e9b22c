/* Several catenary FMUs at once in one C process (no FMI library, no Python of its own): dlopen
 * each FMU's binary, instantiate and initialise them all, then step them side by side with the
 * head held 6 mm up, and print each one's peak contact force, in the order given. Used by
 * tests/test_fmu_isolation.py: two builds that differ in their default contact stiffness must
 * each compute with their own code.
 *
 * usage: fmi2_catenaries N_STEPS STEP {SO RESOURCES_URI GUID vr_head vr_force}...
 */
#include "fmi2_common.h"

static void check(fmi2Status st, const char *what, int i) {
    if (st > 1) { fprintf(stderr, "FMU %d: %s returned %d\n", i, what, st); exit(4); }
}

#define MAX_FMUS 4

int main(int argc, char **argv) {
    int m = (argc - 3) / 5;
    if (argc < 8 || (argc - 3) % 5 || m > MAX_FMUS) {
        fprintf(stderr, "usage: see the source\n");
        return 1;
    }
    int n = atoi(argv[1]);
    double h = atof(argv[2]), head = 0.006, peak[MAX_FMUS] = {0};
    fmi2Component c[MAX_FMUS];
    real_t get[MAX_FMUS], set[MAX_FMUS];
    step_t step[MAX_FMUS];
    fmi2ValueReference vr_head[MAX_FMUS], vr_force[MAX_FMUS];
    for (int i = 0; i < m; i++) {
        char **a = argv + 3 + 5 * i;
        void *lib = dlopen(a[0], RTLD_NOW | RTLD_LOCAL);
        if (!lib) { fprintf(stderr, "dlopen %s: %s\n", a[0], dlerror()); return 2; }
        char name[16];
        snprintf(name, sizeof name, "catenary%d", i + 1);
        c[i] = ((inst_t)sym(lib, "fmi2Instantiate"))(name, 1, a[2], a[1], &callbacks, 0, 0);
        if (!c[i]) { fprintf(stderr, "FMU %d: fmi2Instantiate failed\n", i); return 4; }
        get[i] = (real_t)sym(lib, "fmi2GetReal");
        set[i] = (real_t)sym(lib, "fmi2SetReal");
        step[i] = (step_t)sym(lib, "fmi2DoStep");
        vr_head[i] = atoi(a[3]);
        vr_force[i] = atoi(a[4]);
        check(((setup_t)sym(lib, "fmi2SetupExperiment"))(c[i], 0, 0.0, 0.0, 1, n * h), "setup",
              i);
        check(((mode_t_)sym(lib, "fmi2EnterInitializationMode"))(c[i]), "enterInit", i);
        check(((mode_t_)sym(lib, "fmi2ExitInitializationMode"))(c[i]), "exitInit", i);
    }
    for (int k = 0; k < n; k++)
        for (int i = 0; i < m; i++) {
            double f;
            check(set[i](c[i], &vr_head[i], 1, &head), "setReal", i);
            check(get[i](c[i], &vr_force[i], 1, &f), "getReal", i);
            if (f > peak[i]) peak[i] = f;
            check(step[i](c[i], k * h, h, 1), "doStep", i);
        }
    for (int i = 0; i < m; i++) printf("%.17g\n", peak[i]);
    fflush(stdout);
    _Exit(0); /* skip freeing: pythonfmu 0.7.0 and several instances (master/__main__.py) */
}
