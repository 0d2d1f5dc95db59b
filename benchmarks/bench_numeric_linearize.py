"""Single linearization of remus100: symform vs python-control on a lambdified RHS.

Goal (issue 4): symform >= 50x faster, A and B agree with the baseline to 1e-4
relative (the baseline's finite-difference accuracy).

Two symform numbers are printed: the CasADi virtual machine (a model that has made
fewer than ``NATIVE_HOT_CALLS`` single calls, native compilation off) and the default
steady state of a hot loop (after ``NATIVE_HOT_CALLS`` calls the model compiles the
C Jacobian in a background thread, once, cached on disk, and switches to it when
ready). The goal is checked on
the default.

    python benchmarks/bench_numeric_linearize.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_numeric_baseline import baseline_linearize, baseline_system, best_time  # noqa: E402


def relative_error(M, ref):
    return float(np.abs(M - ref).max() / max(np.abs(ref).max(), 1e-300))


def main() -> int:
    import symform
    from symform.numeric import NATIVE_HOT_CALLS, NumericModel

    model = symform.vehicle("remus100")
    vm_model = NumericModel(model.symbolic, native=False)
    trim = model.trim(speed=1.5)
    sys_, _ = baseline_system(model)

    A_b, B_b = baseline_linearize(sys_, trim.x, trim.u)
    t0 = time.perf_counter()
    for _ in range(NATIVE_HOT_CALLS + 1):  # warm up: the hot-loop switch happens here
        lin = model.linearize(trim)
    t_warm = time.perf_counter() - t0
    model.native("jacobian")  # the hot loop compiles in the background: wait until it is in
    lin_vm = vm_model.linearize(trim)
    err_A, err_B = relative_error(lin.A, A_b), relative_error(lin.B, B_b)

    # Equal ~10 ms timing windows for every contender, best of 30: on a shared machine a
    # longer window is more likely to contain a preemption.
    t_base = best_time(lambda: baseline_linearize(sys_, trim.x, trim.u), repeat=30, number=20)
    t_vm = best_time(lambda: vm_model.linearize(trim), repeat=30, number=800)
    t_sym = best_time(lambda: model.linearize(trim), repeat=30, number=1500)
    native = model.native("jacobian") is not None
    print("single linearization of remus100 at u = 1.5 m/s (12 states, 3 inputs)")
    print(f"  baseline control.nlsys + control.linearize: {t_base * 1e6:9.1f} us")
    print(f"  symform, CasADi virtual machine:            {t_vm * 1e6:9.1f} us "
          f"(ratio {t_base / t_vm:.1f}x)")
    print(f"  symform default, hot loop ({'C-compiled' if native else 'no C compiler'}):"
          f"   {t_sym * 1e6:7.1f} us (ratio {t_base / t_sym:.1f}x; first "
          f"{NATIVE_HOT_CALLS + 1} calls {t_warm:.3f} s, the compile runs in the background)")
    print(f"  VM and compiled A, B identical: "
          f"{np.array_equal(lin.A, lin_vm.A) and np.array_equal(lin.B, lin_vm.B)}")
    print(f"  max relative difference to the baseline A: {err_A:.2e}, B: {err_B:.2e} "
          "(goal <= 1e-4)")
    ratio = t_base / t_sym
    print(f"ratio: {ratio:.1f}x (goal >= 50x)")
    ok = ratio >= 50 and err_A <= 1e-4 and err_B <= 1e-4
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
