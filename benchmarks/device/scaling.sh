# scaling.sh RANKS [LIMIT]: benchmarks/scaling.py on the card(s) of this machine, strong and weak, on case e
# (1.38 M particles, 100 steps) and the true 2D channel (0.27 M, 200 steps), RANKS e.g. 1,2,4,8 (rank r takes
# cuda:(local rank mod GPUs)); each run stopped after LIMIT [s] (default 150). The tables, the logs, the cards
# and their topology come back in one tarball, re-packed after every run.
. "$(dirname "$0")/env.sh"
R=/tmp/scaling; rm -rf $R; mkdir -p $R; t0=$(date +%s)
nvidia-smi --query-gpu=index,name,driver_version --format=csv > $R/card.txt
nvidia-smi topo -m > $R/topo.txt 2>&1
for job in "e_strong --case cases/solitary_e.toml --steps 100" "e_weak --mode weak --case cases/solitary_e.toml --steps 100" \
           "e2d_strong --case cases/solitary_e_2d.toml --steps 200" "e2d_weak --mode weak --case cases/solitary_e_2d.toml --steps 200"; do
  n=${job%% *}
  timeout ${2:-150} python3 benchmarks/scaling.py --device cuda --ranks $1 --repeats 3 ${job#* } --out $R/$n.md > $R/$n.log 2>&1
  echo "$n rc $? $(( $(date +%s) - t0 )) s" | tee -a $R/times.txt
  tar czf $OUT/scaling.tar.gz -C /tmp scaling
done
grep -h -E "^\| [0-9]+ \|" $R/*.md
