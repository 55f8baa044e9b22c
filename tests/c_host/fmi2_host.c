/* A minimal FMI 2.0 co-simulation host (no FMI library, no Python): dlopen two FMU binaries,
 * couple them as master/cosim/loops.py's jacobi loop does, print "t contact_force head_displacement"
 * at every communication point. Used by tests/test_c_host.py.
 *
 * usage: fmi2_host CAT_SO CAT_RESOURCES_URI CAT_GUID CAT_MODEL_ID vr_head vr_force vr_cwd
 *                  PAN_SO PAN_RESOURCES_URI PAN_GUID PAN_MODEL_ID vr_force vr_head vr_init
 *                  N_STEPS STEP [time]
 * (model ids are unused on Linux: the FMI 2 functions have their plain names). With "time"
 * as the last argument the rows are not printed: one line "loop_s N" (the loop's wall time,
 * CLOCK_MONOTONIC, and the steps) instead, for benchmarks/end_to_end.py.
 */
#include <string.h>
#include <time.h>

#include "fmi2_common.h"

typedef struct {
    fmi2Component c;
    setup_t setup;
    mode_t_ enter, exit_;
    real_t get, set;
    step_t step;
    const char *name;
} unit_t;

static void check(fmi2Status st, const char *what, const char *who) {
    if (st > 1) { fprintf(stderr, "%s: %s returned %d\n", who, what, st); _exit(4); }
}

static unit_t load(const char *so, const char *uri, const char *guid, const char *name) {
    unit_t u;
    void *lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen %s: %s\n", so, dlerror()); _exit(2); }
    inst_t inst = (inst_t)sym(lib, "fmi2Instantiate");
    u.setup = (setup_t)sym(lib, "fmi2SetupExperiment");
    u.enter = (mode_t_)sym(lib, "fmi2EnterInitializationMode");
    u.exit_ = (mode_t_)sym(lib, "fmi2ExitInitializationMode");
    u.get = (real_t)sym(lib, "fmi2GetReal");
    u.set = (real_t)sym(lib, "fmi2SetReal");
    u.step = (step_t)sym(lib, "fmi2DoStep");
    u.name = name;
    u.c = inst(name, 1 /* fmi2CoSimulation */, guid, uri, &callbacks, 0, 0);
    if (!u.c) { fprintf(stderr, "%s: fmi2Instantiate failed\n", name); _exit(4); }
    return u;
}

int main(int argc, char **argv) {
    if (argc != 17 && argc != 18) { fprintf(stderr, "usage: see the source\n"); return 1; }
    int timing = argc == 18 && strcmp(argv[17], "time") == 0;
    struct timespec t0, t1;
    unit_t cat = load(argv[1], argv[2], argv[3], "catenary");
    fmi2ValueReference c_head = atoi(argv[5]), c_force = atoi(argv[6]), c_cwd = atoi(argv[7]);
    unit_t pan = load(argv[8], argv[9], argv[10], "pantograph");
    fmi2ValueReference p_force = atoi(argv[12]), p_head = atoi(argv[13]),
                       p_init = atoi(argv[14]);
    int n = atoi(argv[15]);
    double h = atof(argv[16]), w, f, cwd;
    unit_t *units[2] = {&cat, &pan};
    for (int i = 0; i < 2; i++) {
        check(units[i]->setup(units[i]->c, 0, 0.0, 0.0, 1, n * h), "setup", units[i]->name);
        check(units[i]->enter(units[i]->c), "enterInit", units[i]->name);
    }
    check(cat.exit_(cat.c), "exitInit", "catenary");
    check(cat.get(cat.c, &c_cwd, 1, &cwd), "getReal", "catenary");
    check(pan.set(pan.c, &p_init, 1, &cwd), "setReal", "pantograph");  /* head on the wire */
    check(pan.exit_(pan.c), "exitInit", "pantograph");
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (int k = 0; k <= n; k++) {
        double t = k * h;
        check(pan.get(pan.c, &p_head, 1, &w), "getReal", "pantograph");
        check(cat.set(cat.c, &c_head, 1, &w), "setReal", "catenary");
        check(cat.get(cat.c, &c_force, 1, &f), "getReal", "catenary");
        check(pan.set(pan.c, &p_force, 1, &f), "setReal", "pantograph");
        if (!timing) printf("%.17g %.17g %.17g\n", t, f, w);
        if (k == n) break;
        check(cat.step(cat.c, t, h, 1), "doStep", "catenary");
        check(pan.step(pan.c, t, h, 1), "doStep", "pantograph");
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (timing)
        printf("loop_s %.6f %d\n", (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec), n);
    fflush(stdout);
    _exit(0);  /* skip freeing: pythonfmu 0.7.0 and several instances (master/__main__.py) */
}
