# @package _global_
# The baseline: the fast preset as it is (configs/experiment/fast.yaml). One lever of the issue-15 search
# (configs/hparams_search/hex.yaml); every other file here changes one thing against it, or says which several.
{}
