// MuJoCo through its C API, the fastest fair form of the peer for bench/mujoco/compare.py:
// the same MJCF, step and piecewise-constant tool force as robomach's case-2 run, one mj_step per
// step in a plain C loop (no Python, no rollout state recording), the tool-site position read
// after each step into a preallocated buffer.
//
// Usage: step_loop MODEL.xml FORCES.f64 STEPS OUT.f64
//   FORCES.f64: little-endian doubles, one (fx, fy, fz) row per step of the force cycle (cycled);
//   OUT.f64:    the tool-site position (x, y, z) of every step (as rollout's framepos sensor).
// Prints "RESULT wall_s <s> cpu_s <s>" for the loop alone (model loading excluded).
#include <mujoco/mujoco.h>

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double seconds(clockid_t clock) {
  struct timespec t;
  clock_gettime(clock, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char** argv) {
  if (argc != 5) {
    fprintf(stderr, "usage: %s MODEL.xml FORCES.f64 STEPS OUT.f64\n", argv[0]);
    return 2;
  }
  char error[1000] = "";
  mjModel* m = mj_loadXML(argv[1], NULL, error, sizeof error);
  if (!m) {
    fprintf(stderr, "%s: %s\n", argv[1], error);
    return 2;
  }
  mjData* d = mj_makeData(m);
  FILE* f = fopen(argv[2], "rb");
  if (!f) {
    perror(argv[2]);
    return 2;
  }
  fseek(f, 0, SEEK_END);
  long bytes = ftell(f);
  fseek(f, 0, SEEK_SET);
  long rows = bytes / (3 * (long)sizeof(double));
  double* forces = malloc((size_t)bytes);
  if (rows < 1 || fread(forces, sizeof(double), (size_t)(3 * rows), f) != (size_t)(3 * rows)) {
    fprintf(stderr, "%s: expected (fx, fy, fz) rows of doubles\n", argv[2]);
    return 2;
  }
  fclose(f);
  long steps = atol(argv[3]);
  double* out = malloc(sizeof(double) * 3 * (size_t)steps);
  int site = mj_name2id(m, mjOBJ_SITE, "tool");
  if (site < 0 || m->nu != 3) {
    fprintf(stderr, "model needs a site 'tool' and three actuators\n");
    return 2;
  }
  mj_forward(m, d);
  double w0 = seconds(CLOCK_MONOTONIC), c0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
  for (long k = 0; k < steps; ++k) {
    const double* fk = forces + 3 * (k % rows);
    d->ctrl[0] = fk[0];
    d->ctrl[1] = fk[1];
    d->ctrl[2] = fk[2];
    mj_step(m, d);
    // site_xpos is from the forward pass inside this mj_step (the state at the start of the
    // step), which is what rollout's framepos sensor records: no extra kinematics call.
    out[3 * k + 0] = d->site_xpos[3 * site + 0];
    out[3 * k + 1] = d->site_xpos[3 * site + 1];
    out[3 * k + 2] = d->site_xpos[3 * site + 2];
  }
  double wall = seconds(CLOCK_MONOTONIC) - w0, cpu = seconds(CLOCK_PROCESS_CPUTIME_ID) - c0;
  f = fopen(argv[4], "wb");
  if (!f || fwrite(out, sizeof(double), (size_t)(3 * steps), f) != (size_t)(3 * steps)) {
    perror(argv[4]);
    return 2;
  }
  fclose(f);
  printf("RESULT wall_s %.6f cpu_s %.6f\n", wall, cpu);
  mj_deleteData(d);
  mj_deleteModel(m);
  free(forces);
  free(out);
  return 0;
}
