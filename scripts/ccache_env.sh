# Sourced by the build scripts from the repository root: one compiler cache
# outside the clone, with paths taken relative to the clone so that every
# fresh clone (CI) hits the same entries.
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
export CCACHE_BASEDIR=$PWD
mkdir -p "$CCACHE_DIR"
