csv:
  # Lightning's CSVLogger, except that a run resumed in its own directory keeps the rows logged before its checkpoint
  _target_: slgcm.training.loggers.ResumableCSVLogger
  save_dir: ${paths.output_dir}
  name: csv
  version: ""
