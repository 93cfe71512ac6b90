#!/usr/bin/env bash
# Print, one per line, the Debian packages that ship the shared libraries the
# given executables load (ldd, then dpkg -S). Run in the image's build stage so
# the runtime stage installs exactly these; fails when a library has no package.
set -euo pipefail
[ $# -gt 0 ] || { echo "usage: $0 EXECUTABLE..." >&2; exit 2; }
for exe in "$@"; do [ -x "$exe" ] || { echo "$0: $exe is not an executable" >&2; exit 2; }; done

# usrmerge: ldd may print /lib/... for a file a package lists under /usr/lib/... (or back).
owner() {
  for p in "$1" "/usr$1" "${1#/usr}" "$(realpath "$1")"; do
    if out=$(dpkg -S "$p" 2>/dev/null); then
      echo "$out" | head -n1 | cut -d: -f1
      return 0
    fi
  done
  return 1
}

if ldd "$@" | grep -F "not found" >&2; then
  echo "$0: unresolved libraries above" >&2
  exit 1
fi
ldd "$@" | awk '$2 == "=>" && $3 ~ /^\// {print $3} NF == 2 && $1 ~ /^\// {print $1}' | sort -u |
  while read -r lib; do
    pkg=$(owner "$lib") || { echo "$0: no package ships $lib" >&2; exit 1; }
    echo "$pkg"
  done | sort -u
