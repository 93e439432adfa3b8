# ruff: noqa  (a reviewer's probe script, run by hand; not part of the suite)
"""Peak allocation (tracemalloc) of simulate and of the whole run_scenario vs the estimate."""
import sys, tracemalloc, warnings
sys.path.insert(0, "tests")
from test_scenario_resources import leaders  # noqa: E402
from gfc_verify import dmpc
from gfc_verify.pipeline import run_scenario
from gfc_verify.problems import compile_cache
from gfc_verify.scenario import loads_scenario
from gfc_verify.scenario.resources import estimate_resources

def peak(fn):
    compile_cache.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tracemalloc.start()
        try:
            fn(); return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

n, N, W, n_obs, steps, mode = (int(a) for a in sys.argv[1:6]) + (sys.argv[6],) if False else (int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6])
text = leaders(n, N, W, n_obs=n_obs, steps=steps)
sc = loads_scenario(text, "probe.toml")
est = estimate_resources(sc, steps).memory_bytes
fn = (lambda: dmpc.simulate(sc, steps=steps)) if mode == "sim" else (lambda: run_scenario(sc, steps=steps, plots=False))
p = peak(fn)
print(f"n={n} N={N} W={W} obs={n_obs} steps={steps} mode={mode}: estimate {est/2**20:.1f} MiB, peak {p/2**20:.1f} MiB, peak/estimate {p/est:.2f}")
