#!/usr/bin/env bash
# Real logs that no one here wrote, for docs/real-data.md (issue 17): fetched into data/real/ (gitignored: the files
# are third-party and are not committed) at pinned commits of their public repositories, each checked against the
# sha256 recorded below.
#
#   scripts/real_logs.sh [DEST]          # default DEST: data/real
#
# Sources (commit, path, licence):
#   RatInABox-Lab/RatInABox @ 191df1fbccae8f5e570d84956a50173f713ca8a0, ratinabox/data/sargolini.npz
#     The rat's tracked path of Sargolini et al. (2006), Science 312:758 (doi:10.1126/science.1125572): 600 s in a
#     1 m x 1 m box, t (29800,) s and pos (29800, 2) m at 50 Hz. Downloaded by RatInABox from
#     https://www.ntnu.edu/kavli/research/grid-cell-data and republished "with permission from Profs. Edvard Moser
#     and Francesca Sargolini" (ratinabox/data/README.md); the repository is MIT-licensed. Cite the paper.
#   MichaelGrupp/evo @ 26d0953d4da0f0cb56f90ba6269a15e72f69d3ad, test/data/KITTI_00_gt.txt (+ KITTI_00_gt_times.txt)
#     The ground-truth poses of KITTI odometry sequence 00 (a car driving through Karlsruhe, 470.6 s, 4541 poses,
#     3x4 [R|t] rows in the camera frame) and their stamps. KITTI: Geiger et al., CVPR 2012, licensed
#     CC BY-NC-SA 3.0 (http://www.cvlibs.net/datasets/kitti/); the evo repository is GPL-3.0.
#   MichaelGrupp/evo @ the same commit, test/data/fr2_desk_groundtruth.txt
#     The motion-capture ground truth of TUM RGB-D freiburg2_desk (a hand-held Kinect around a desk, 99.4 s,
#     TUM format). TUM RGB-D: Sturm et al., IROS 2012, licensed CC BY 4.0; the evo repository is GPL-3.0.
#
# Each file comes from GITHUB_RAW (default https://raw.githubusercontent.com) with curl, or, when MIRROR_DIR holds
# bare git mirrors named OWNER+NAME/repo (as on the machine where docs/real-data.md was written), from them with
# `git show`. A file already there with the right sha256 is kept.
set -euo pipefail

DEST=${1:-data/real}
GITHUB_RAW=${GITHUB_RAW:-https://raw.githubusercontent.com}
MIRROR_DIR=${MIRROR_DIR:-}
mkdir -p "$DEST"

# repo commit path sha256
FILES=(
  "RatInABox-Lab/RatInABox 191df1fbccae8f5e570d84956a50173f713ca8a0 ratinabox/data/sargolini.npz 6911a18f3c3216cf0e1cc5d9b41495640cf75b66bfe481fe6db7c4c5d4bbb1b2"
  "MichaelGrupp/evo 26d0953d4da0f0cb56f90ba6269a15e72f69d3ad test/data/KITTI_00_gt.txt 90791a4113df979b149fa9e1104e960ea59f525a8318a202dbb6aec1a3d88793"
  "MichaelGrupp/evo 26d0953d4da0f0cb56f90ba6269a15e72f69d3ad test/data/KITTI_00_gt_times.txt 99a2899466cdc28dd292b4856d214a8b0aab035b91b02bb6afcb4ff363e7d421"
  "MichaelGrupp/evo 26d0953d4da0f0cb56f90ba6269a15e72f69d3ad test/data/fr2_desk_groundtruth.txt 0d8e0119a4e9592b886c5ca954472c3270c01814dd2059fbe196d5c24c8f3d17"
)

for entry in "${FILES[@]}"; do
  read -r repo commit path sha <<<"$entry"
  out="$DEST/$(basename "$path")"
  if [[ -f "$out" ]] && [[ "$(sha256sum "$out" | cut -d' ' -f1)" == "$sha" ]]; then
    echo "kept    $out"
    continue
  fi
  tmp="$out.tmp-$$"
  mirror="$MIRROR_DIR/${repo/\//+}/repo"
  if [[ -n "$MIRROR_DIR" && -d "$mirror" ]]; then
    git --git-dir="$mirror" show "$commit:$path" >"$tmp"
  else
    curl -fsSL "$GITHUB_RAW/$repo/$commit/$path" -o "$tmp"
  fi
  got=$(sha256sum "$tmp" | cut -d' ' -f1)
  if [[ "$got" != "$sha" ]]; then
    rm -f "$tmp"
    echo "real_logs.sh: error: expected sha256 $sha for $repo@$commit:$path, got $got; the source changed" >&2
    exit 2
  fi
  mv "$tmp" "$out"
  echo "fetched $out  ($repo@${commit:0:12}:$path, sha256 ${sha:0:12}...)"
done
