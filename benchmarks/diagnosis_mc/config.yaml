# Monte-Carlo benchmark of the diagnosis (docs/benchmark-diagnosis.md).  Override on
# the command line, e.g.  --config size=full   or   --config size=quick limit=3
size: quick            # quick (60 scenarios), full (180) or test (6): hafo_id.bench.scenarios.SIZES
limit: 0               # run only the first `limit` scenarios of the size (0: all of them)
work_dir: benchmarks/diagnosis_mc/work       # plant records and per-scenario chains (gitignored)
results_dir: benchmarks/results              # diagnosis_mc.json (full), diagnosis_mc_<size>.json otherwise
pipeline_config: config/config.yaml          # the stages' settings (ingest, leakage, diagnosis)
numba_cache: shared    # shared: numba's usual cache; fresh: every job compiles into its own cache
