#!/bin/bash
# Cluster template: one rank per GPU. Use it on a Slurm cluster with the
# site's MPI (install distsph without the `mpi` extra so mpi4py loads it).
# Edit nodes/GPUs, the module line and the case, then: sbatch launch/slurm.sbatch
#SBATCH --job-name=distsph
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --gpus-per-node=4
#SBATCH --cpus-per-task=8
#SBATCH --time=12:00:00
#SBATCH --signal=TERM@300         # SIGTERM to the ranks 5 min before the limit: they checkpoint and stop (exit 4)
set -euo pipefail
# module load openmpi cuda        # site specific: the MPI that mpi4py was built against
CASE=${CASE:-cases/solitary_e.toml}
OUT=${OUT:-runs/$SLURM_JOB_ID}    # resubmitting to continue: export OUT=runs/<first job id> RESTART=1
PYTHON=${PYTHON:-$PWD/.venv/bin/python}   # the environment distsph was installed in
export WARP_CACHE_PATH=${WARP_CACHE_PATH:-$PWD/.warp-cache}
"$PYTHON" -c "import mpi4py.MPI as M; print('mpi4py uses', M.Get_library_version().splitlines()[0])"
# Each rank picks cuda:<node-local rank>; checkpoints every 30 min of wall time.
if [ "${RESTART:-0}" = 1 ]; then
  srun "$PYTHON" -m distsph.cli run --restart "$OUT"
else
  srun "$PYTHON" -m distsph.cli run "$CASE" --out "$OUT" --set output.checkpoint_wall=1800
fi
