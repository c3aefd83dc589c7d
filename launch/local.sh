#!/usr/bin/env bash
# One machine (laptop, workstation, one GPU node): N ranks, one slab each.
# Use it when all ranks fit on this machine. With the MPICH wheel (the `mpi`
# extra) nothing else is needed: it runs as root and with more ranks than
# cores. With Open MPI add --allow-run-as-root (as root) and --oversubscribe
# (more ranks than cores). Ranks pick cuda:<local rank % GPUs> when GPUs are
# present, or pass --device cpu.
#   launch/local.sh N CASE [distsph run options...]
# PYTHON (default: the checkout's .venv/bin/python) names the interpreter, a path or a command on PATH;
# the mpiexec beside it is used (the launcher of the MPI that mpi4py uses), else the one on PATH.
set -euo pipefail
n=${1:?number of ranks}; shift
here=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-$here/.venv/bin/python}
py=$(command -v "$py") || { echo "launch/local.sh: no Python at ${PYTHON:-$here/.venv/bin/python} (set PYTHON)" >&2; exit 2; }
mpiexec=$(dirname "$py")/mpiexec
[ -x "$mpiexec" ] || mpiexec=$(command -v mpiexec) || { echo "launch/local.sh: no mpiexec beside $py or on PATH" >&2; exit 2; }
exec "$mpiexec" -n "$n" "$py" -m distsph.cli run "$@"
