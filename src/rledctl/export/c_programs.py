"""The programs around an exported controller: ``main.c``, ``timing.c`` and the Makefile.

The example reads CSV measurements on stdin and writes u on stdout, the timing program
measures the CPU time of one step, and the Makefile builds the static and shared
libraries from the same objects.
"""

from __future__ import annotations

from rledctl.export.c_api import Description, inputs_in_c_order
from rledctl.export.trace import TracedLaw

__all__ = ["example_c", "makefile", "timing_c"]


def example_c(tl: TracedLaw, desc: Description) -> str:
    """``main.c``: CSV rows of measurements on stdin → CSV rows of u on stdout."""
    P, M = tl.name, tl.name.upper()
    order = inputs_in_c_order(tl)
    has_ref = tl.ref_fn is not None
    n_meas = len(order)
    cols = " ".join(f"{k}_1..{k}_N," for k in order)
    meas_ptrs = ", ".join(f"v + {i} * {M}_N" for i in range(n_meas))
    ref_ptrs = ", ".join(f"v + {n_meas + i} * {M}_N" for i in range(4))
    header_u = ",".join(f"u_{j}" for j in desc.joint_names)
    with_ref = " and, with --ref," if has_ref else " and always (no internal reference),"
    internal = (
        f"""    if (!use_ref) {{
      rc = k == 0 ? {P}_init(&s, sizeof s, NULL, {meas_ptrs}, u)
                  : {P}_step(&s, k, {meas_ptrs}, u);
    }} else"""
        if has_ref
        else "   "
    )
    return f"""/* main.c: try the exported controller without rledctl.
 *
 *   {P}_example [--ref] < samples.csv > u.csv
 *
 * Each input row is one sample k = 0, 1, 2, ... (t_k = k Ts, Ts = {M}_TS s): the columns
 *   {cols.rstrip(",")}
 * (N = {M}_N, joints in the order of README.md){with_ref}
 *   q_d_1..N, qd_dot_1..N, qd_ddot_1..N, qd_dddot_1..N.
 * Blank lines, lines starting with '#' and a header line (not starting with a number) are
 * skipped. Each output row is u_1..u_N [V] of that sample, printed with 17 digits.
 * Row 0 is {P}_init (sample 0), the others {P}_step (or the _ref variants).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "{P}_controller.h"

#define COLS_ ({n_meas + 4} * {M}_N)
#define LINE_ (64 * COLS_ + 256)

static int parse_(const char *p, double *v, int want) {{
  char *end;
  int i;
  for (i = 0; i < want; ++i) {{
    v[i] = strtod(p, &end);
    if (end == p) return -1;
    p = end;
    while (*p == ' ' || *p == '\\t') ++p;
    if (i + 1 < want) {{
      if (*p != ',') return -1;
      ++p;
    }}
  }}
  while (*p == ' ' || *p == '\\t' || *p == '\\r' || *p == '\\n' || *p == ',') ++p;
  return *p == '\\0' ? 0 : -1;
}}

int main(int argc, char **argv) {{
  static char line[LINE_];
  double v[COLS_], u[{M}_N];
  {P}_state s;
  long long k = 0, row = 0;
  int use_ref = {0 if has_ref else 1}, want, rc, j;
  if (argc > 1 && strcmp(argv[1], "--ref") == 0) use_ref = 1;
  else if (argc > 1) {{
    fprintf(stderr, "usage: %s [--ref] < samples.csv\\n", argv[0]);
    return 2;
  }}
  want = ({n_meas} + (use_ref ? 4 : 0)) * {M}_N;
  printf("{header_u}\\n");
  while (fgets(line, sizeof line, stdin)) {{
    char *p = line;
    ++row;
    while (*p == ' ' || *p == '\\t') ++p;
    if (*p == '\\0' || *p == '\\n' || *p == '\\r' || *p == '#') continue;
    if (k == 0 && !(*p == '-' || *p == '+' || *p == '.' || (*p >= '0' && *p <= '9'))) continue;
    if (parse_(p, v, want) != 0) {{
      fprintf(stderr, "line %lld: expected %d comma-separated numbers\\n", row, want);
      return 1;
    }}
{internal} {{
      rc = k == 0 ? {P}_init_ref(&s, sizeof s, NULL, {meas_ptrs}, {ref_ptrs}, u)
                  : {P}_step_ref(&s, {meas_ptrs}, {ref_ptrs}, u);
    }}
    if (rc != {M}_OK && rc != {M}_ERR_NONFINITE) {{
      fprintf(stderr, "line %lld: %s\\n", row, {P}_strerror(rc));
      return 1;
    }}
    for (j = 0; j < {M}_N; ++j) printf(j ? ",%.17g" : "%.17g", u[j]);
    printf("\\n");
    ++k;
  }}
  return 0;
}}
"""


def timing_c(tl: TracedLaw, desc: Description) -> str:
    """``timing.c``: the CPU time of one step (median of repeats of many samples)."""
    P, M = tl.name, tl.name.upper()
    order = inputs_in_c_order(tl)
    has_ref = tl.ref_fn is not None
    n_meas = len(order)
    meas = ", ".join(f"in + ({n_meas} * j + {i}) * {M}_N" for i in range(n_meas))
    meas0 = meas.replace("j", "0")
    if has_ref:
        first = f"{P}_init(&s, sizeof s, NULL, {meas0}, u)"
        step = f"{P}_step(&s, k, {meas}, u)"
    else:
        first = f"{P}_init_ref(&s, sizeof s, NULL, {meas0}, ref, ref, ref, ref, u)"
        step = f"{P}_step_ref(&s, {meas}, ref, ref, ref, ref, u)"
    variant = f"{P}_step" if has_ref else f"{P}_step_ref"
    return f"""/* timing.c: CPU time per {variant} (thread CPU clock), median of repeats.
 *   {P}_timing [samples [repeats]]   prints one line: ns_per_step=<median> min=<min> samples=<n>
 * The measurements are the defaults' neighbourhood (q = 0.01 sin(...), I = 0.1 cos(...)):
 * the generated code is branch-free but for the projection, so any input costs the same. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "{P}_controller.h"

#define BLOCK_ 64

static double now_(void) {{
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double) ts.tv_sec + 1e-9 * (double) ts.tv_nsec;
}}

static int cmp_(const void *a, const void *b) {{
  double x = *(const double *) a, y = *(const double *) b;
  return (x > y) - (x < y);
}}

int main(int argc, char **argv) {{
  static double in[BLOCK_ * {n_meas} * {M}_N];
  double ref[{M}_N] = {{0}}, u[{M}_N], times[64], sink = 0.0;
  {P}_state s;
  long long k = 0, samples = argc > 1 ? atoll(argv[1]) : 100000;
  int repeats = argc > 2 ? atoi(argv[2]) : 7, r, i, j;
  if (samples < 1) samples = 1;
  if (repeats < 1) repeats = 1;
  if (repeats > 64) repeats = 64;
  for (j = 0; j < BLOCK_; ++j) {{
    for (i = 0; i < {n_meas} * {M}_N; ++i) in[j * {n_meas} * {M}_N + i] = 0.01 * sin(0.1 * j + i);
  }}
  (void) ref;
  for (r = 0; r < repeats; ++r) {{
    double t0;
    long long m;
    if ({first} != {M}_OK) return 1;
    k = 0;
    t0 = now_();
    for (m = 0; m < samples; ++m) {{
      j = (int) (m % BLOCK_);
      ++k;
      if ({step} < {M}_ERR_SAMPLE) return 1;
      sink += u[0];
    }}
    times[r] = (now_() - t0) / (double) samples;
  }}
  qsort(times, (size_t) repeats, sizeof times[0], cmp_);
  printf("ns_per_step=%.2f min=%.2f samples=%lld repeats=%d sink=%g\\n",
         1e9 * times[repeats / 2], 1e9 * times[0], samples, repeats, sink);
  return 0;
}}
"""


def makefile(tl: TracedLaw) -> str:
    """The Makefile: static library, shared library (same objects), example, timing."""
    P = tl.name
    return f"""# Builds the exported '{P}' controller: make (static library + example), make shared
# (lib{P}.so from the same objects), make timing (CPU time per step), make clean.
# The objects are built once, position-independent, and go into both libraries: the
# shared one is what rledctl's harness loads, the static one what a drive links.
CC ?= cc
AR ?= ar
CFLAGS = -std=c99 -Wall -Wextra -Werror -O2 -ffp-contract=off -fPIC
EXTRA_CFLAGS ?=
LDLIBS = -lm

OBJS = {P}_law.o {P}_controller.o
HEADERS = {P}_controller.h {P}_law.h

.PHONY: all shared timing clean

all: lib{P}.a {P}_example

shared: lib{P}.so

timing: {P}_timing
\t./{P}_timing

lib{P}.a: $(OBJS)
\t$(AR) rcs $@ $(OBJS)

lib{P}.so: $(OBJS)
\t$(CC) -shared -o $@ $(OBJS) $(LDLIBS)

{P}_example: main.o lib{P}.a
\t$(CC) -o $@ main.o lib{P}.a $(LDLIBS)

{P}_timing: timing.o lib{P}.a
\t$(CC) -o $@ timing.o lib{P}.a $(LDLIBS)

%.o: %.c $(HEADERS)
\t$(CC) $(CFLAGS) $(EXTRA_CFLAGS) -c -o $@ $<

clean:
\trm -f *.o lib{P}.a lib{P}.so {P}_example {P}_timing
"""
