# the directory of this run (Hydra's run or sweep-job directory)
output_dir: ${hydra:runtime.output_dir}
