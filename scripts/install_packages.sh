#!/usr/bin/env bash
# Installs the Debian packages of scripts/packages.txt carrying any of the
# given tags; does nothing (and needs no network) when all are present.
#   scripts/install_packages.sh TAG...
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t packages < <(awk -v tags=" $* " 'index(tags, " " $1 " ") {print $2}' scripts/packages.txt)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
((${#missing[@]} == 0)) && exit 0
echo "install_packages: installing ${missing[*]}"
SUDO=""
[[ $(id -u) -ne 0 ]] && SUDO=sudo
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
