#!/bin/sh
# install-packages TAG...: apt-get installs the scripts/packages.txt lines
# carrying one of the tags, so the image and scripts/setup.sh share one list.
# SKIP_PACKAGES: an extended regex of names to leave out (the CUDA variant
# brings its own LibTorch).
set -eu
list=/usr/local/share/depth/packages.txt
tags=" $* "
packages=$(awk -v tags="$tags" '!/^#/ && NF == 2 && index(tags, " " $1 " ") {print $2}' "$list")
if [ -n "${SKIP_PACKAGES:-}" ]; then
  packages=$(printf '%s\n' $packages | grep -Ev "$SKIP_PACKAGES" || true)
fi
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $packages
rm -rf /var/lib/apt/lists/*
