# Run and sweep directories (relative to the launch directory; both are gitignored).
run:
  dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
sweep:
  dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
# `slgcm-train --help` ends with the exit codes
help:
  footer: |-
    Exit status: 0 done (or nothing left to do: a finished run is not rerun); 1 failure at run time (full disk,
    diverging loss: rerun once fixed, the run resumes from checkpoints/last.ckpt); 2 invalid input (an override,
    the dataset, ckpt_path, a run with no bound); 130/143 interrupted by SIGINT/SIGTERM (resume with ckpt_path=).

    Powered by Hydra (https://hydra.cc)
    Use --hydra-help to view Hydra specific help
