# Sourced by the build scripts from the repository root: one compiler cache
# outside the clone, with paths taken relative to the clone so that every
# fresh clone (CI) hits the same entries.
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
export CCACHE_BASEDIR=$PWD
# Builds with debug info (fuzz, sanitizers) would otherwise hash the build
# directory's absolute path and miss in every new clone.
export CCACHE_NOHASHDIR=true
mkdir -p "$CCACHE_DIR"
# Precompiled headers (DEPTH_PRECOMPILED_HEADERS) are cached only with these.
export CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
