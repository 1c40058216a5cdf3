# Default workflow profile: Snakemake (>= 9) reads profiles/default/ of the working
# directory or of the Snakefile's folder on every run unless told
# `--workflow-profile none`, so `snakemake reproduce-all` needs no flags.
# Local runs must be given a number of cores; this gives all of the machine's.
# Anything on the command line (e.g. --cores 2) overrides it.  With a cluster
# profile (profiles/slurm) the limit on cores does not apply to submitted jobs.
cores: all
