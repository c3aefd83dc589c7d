# Sourced first by every device script: what each call needs, and a refusal without DISTSPH_COMMIT
# (the copied tree has a stale git, so runs and tables would record an old commit; README.md here).
: "${DISTSPH_COMMIT:?set DISTSPH_COMMIT=<commit of the tree sent>: the copied tree has a stale git (benchmarks/device/README.md)}"
export DISTSPH_COMMIT WARP_CACHE_PATH=/tmp/wcache PYTHONUNBUFFERED=1
