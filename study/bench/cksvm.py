"""``cksvm`` suite: the cylindrical kernel's and the CK-SVM's speed and memory.

Figures (see BENCHMARKS.md, "CK-SVM"):

* ``gram_160``: median time of the vectorised 160 x 160 cylindrical-distance
  Gram on (4, 11, 5) maps, the literal per-pair loop's time, their ratio and
  the largest relative difference;
* ``calibration``: wall time of ``make_intent_classifier(...).fit`` on 80 % of
  a simulated participant's 200 windows (features, standardisation and the
  whole hyperparameter search), the held-out accuracy and the chosen
  hyperparameters, for ``ck-svm`` and ``rbf-svm``;
* ``predict_single_window_ms``: p50 / p99 of classifying one raw window
  (45, 11, 5) with the fitted CK-SVM pipeline, wall time and the process's
  CPU time, and a control (a busy loop as long as the median predict, timed
  alike: on a shared machine the wall-time tail is the scheduler's); the
  1-minute load average is recorded alongside;
* ``peak_memory_mb``: tracemalloc peak (numpy allocations included) of the
  calibration, and the process's peak resident set size;
* ``gram_scaling``: median Gram time at n = 160, 1000, 4000 (4000 skipped
  with ``quick``).
"""

from __future__ import annotations

import functools
import os
import resource
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["run"]

_PARTICIPANT = 1


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _gram_160(quick: bool) -> dict[str, Any]:
    from interfaces.tactile.kernel import cylindrical_distances, cylindrical_distances_reference

    maps = np.random.default_rng(0).normal(size=(160, 4, 11, 5))
    fast = cylindrical_distances(maps, maps, delta=1.0)
    fast_s = _median_time(lambda: cylindrical_distances(maps, maps, delta=1.0), 5 if quick else 21)
    rows = 16 if quick else 160  # quick: time 16 rows of the loop and scale to 160
    start = time.perf_counter()
    slow = cylindrical_distances_reference(maps[:rows], maps, delta=1.0)
    loop_s = (time.perf_counter() - start) * (160 / rows)
    rel = float(np.max(np.abs(fast[:rows] - slow)) / np.max(np.abs(slow)))
    return {
        "vectorised_ms": 1e3 * fast_s,
        "literal_loop_s": loop_s,
        "literal_loop_rows_timed": rows,
        "ratio": loop_s / fast_s,
        "max_relative_difference": rel,
    }


def _calibration(quick: bool) -> tuple[dict[str, Any], Any, np.ndarray]:
    from sklearn.model_selection import train_test_split

    from interfaces.tactile import grip_dataset, make_intent_classifier

    X, y = grip_dataset(_PARTICIPANT)
    X_train, X_test, y_train, y_test = train_test_split(X, y, test_size=0.2, stratify=y, random_state=0)
    out: dict[str, Any] = {"windows": int(X.shape[0]), "train": int(X_train.shape[0])}
    fitted = None
    for method in ("ck-svm", "rbf-svm"):
        times = []
        for _ in range(1 if quick else 5):
            model = make_intent_classifier(method, random_state=0)
            start = time.perf_counter()
            model.fit(X_train, y_train)
            times.append(time.perf_counter() - start)
        search = model[-1]
        out[method] = {
            "fit_s_median": float(np.median(times)),
            "fit_s_all": times,
            "test_accuracy": float(np.mean(model.predict(X_test) == y_test)),
            "best_params": {k: float(v) for k, v in search.best_params_.items()},
            "candidates": len(search.cv_results_["params"]),
        }
        if method == "ck-svm":
            fitted = model
            out[method]["n_support_vectors"] = int(search.best_estimator_.support_.size)
            out[method]["min_eigenvalue_training_gram"] = search.best_estimator_.min_eigenvalue_
    return out, fitted, X_test


def _predict(model: Any, windows: np.ndarray, quick: bool) -> dict[str, float]:
    n = 200 if quick else 2000
    for i in range(20):  # warm up
        model.predict(windows[i % len(windows)][None])
    wall = np.empty(n)
    cpu = np.empty(n)
    for i in range(n):
        window = windows[i % len(windows)][None]
        start, start_cpu = time.perf_counter(), time.process_time()
        model.predict(window)
        wall[i] = time.perf_counter() - start
        cpu[i] = time.process_time() - start_cpu
    # Control: a busy loop as long as the median predict, timed the same way.
    # Its tail is the machine's (scheduler, other jobs), not the classifier's.
    spin = float(np.median(wall))
    control = np.empty(n)
    for i in range(n):
        start = time.perf_counter()
        while time.perf_counter() - start < spin:
            pass
        control[i] = time.perf_counter() - start
    return {
        "control_busy_loop_p50": float(np.percentile(control, 50) * 1e3),
        "control_busy_loop_p99": float(np.percentile(control, 99) * 1e3),
        "p50": float(np.percentile(wall, 50) * 1e3),
        "p99": float(np.percentile(wall, 99) * 1e3),
        "cpu_p50": float(np.percentile(cpu, 50) * 1e3),
        "cpu_p99": float(np.percentile(cpu, 99) * 1e3),
        "calls": n,
        "load_average_1min": os.getloadavg()[0],
    }


def _peak_memory() -> dict[str, float]:
    from sklearn.model_selection import train_test_split

    from interfaces.tactile import grip_dataset, make_intent_classifier

    X, y = grip_dataset(_PARTICIPANT)
    X_train, _, y_train, _ = train_test_split(X, y, test_size=0.2, stratify=y, random_state=0)
    tracemalloc.start()
    make_intent_classifier("ck-svm", random_state=0).fit(X_train, y_train)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "ck_svm_calibration_traced_peak_mb": peak / 2**20,
        "process_max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def _gram_scaling(quick: bool) -> dict[str, dict[str, float]]:
    from interfaces.tactile.kernel import cylindrical_distances

    out = {}
    for n in (160, 1000) if quick else (160, 1000, 4000):
        maps = np.random.default_rng(n).normal(size=(n, 4, 11, 5))
        repeats = 3 if n <= 1000 else 1
        tracemalloc.start()
        seconds = _median_time(functools.partial(cylindrical_distances, maps, maps, delta=1.0), repeats)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out[str(n)] = {"seconds": seconds, "traced_peak_mb": peak / 2**20, "repeats": repeats}
    return out


def run(quick: bool) -> dict[str, Any]:
    """All CK-SVM figures as a JSON-serialisable dict (times in the key's unit)."""
    gram = _gram_160(quick)
    calibration, model, X_test = _calibration(quick)
    return {
        "gram_160": gram,
        "calibration": calibration,
        "predict_single_window_ms": _predict(model, X_test, quick),
        "peak_memory_mb": _peak_memory(),
        "gram_scaling": _gram_scaling(quick),
    }
