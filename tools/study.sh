#!/usr/bin/env bash
# The accuracy-versus-time study (tools/study.py): installs matplotlib when
# missing, builds penumbra when there is no executable, and runs the study at
# nice priority. Options are passed on: --quick, --scenes a,b, --threads N,
# --ref-spp N, --points N, --exe PATH, --out DIR, --keep.
#   bash tools/study.sh --quick          # smoke run, a few points per curve
#   bash tools/study.sh                  # the full sweeps (about 7 min on 2 cores)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# apt installs matplotlib for Debian's own python, which a pyenv or venv
# python3 earlier on PATH does not see: use Debian's where there is one.
py=python3; [ -x /usr/bin/python3 ] && py=/usr/bin/python3
if ! "$py" -c 'import matplotlib' 2>/dev/null; then
  echo "study: installing python3-matplotlib"
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo=sudo
  $sudo apt-get install -y -q python3-matplotlib >/dev/null \
    || { $sudo apt-get update -q >/dev/null && $sudo apt-get install -y -q python3-matplotlib >/dev/null; }
fi
build="${BUILD_DIR:-$root/build}"
export PENUMBRA="${PENUMBRA:-$build/penumbra}"
if [ ! -x "$PENUMBRA" ]; then
  echo "study: no $PENUMBRA; building into $build"
  BUILD_DIR="$build" bash "$root/tools/build.sh"
fi
exec nice -n 10 "$py" "$root/tools/study.py" "$@"
