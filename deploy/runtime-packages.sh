#!/usr/bin/env bash
# Prints the Debian packages that own the shared libraries the given binaries load (ldd: direct and
# indirect), one per line, sorted. The Dockerfile installs exactly these in its runtime stage, so the
# runtime cannot drift from the link line. Fails (exit 1) when a library is "not found" or belongs to no
# installed package.
#
#   deploy/runtime-packages.sh build/bin/lucentd build/bin/lucent
set -euo pipefail
if (($# == 0)); then
  echo "usage: $0 BINARY..." >&2
  exit 2
fi
linked=$(ldd "$@")
if grep 'not found' <<<"$linked" >&2; then
  echo "runtime-packages.sh: the libraries above are missing" >&2
  exit 1
fi

# dpkg knows a file by the path its package ships (/lib/... or /usr/lib/... on bookworm, before the /usr
# merge of dpkg's database) and a symlink by its own name: each library is looked up as its path, with
# /usr toggled, then as the resolved file (alternatives such as libblas.so.3), likewise; the first
# candidate with an owner wins. One dpkg-query call for all candidates (it reads the whole database).
mapfile -t libs < <(awk '$2 == "=>" && $3 ~ /^\// { print $3 } $1 ~ /^\// && $1 !~ /:$/ { print $1 }' <<<"$linked" | sort -u)
if ((${#libs[@]} == 0)); then
  echo "runtime-packages.sh: ldd listed no shared libraries for $*" >&2
  exit 1
fi
candidates() {
  local p alt
  for p in "$1" "$(readlink -f "$1")"; do
    for alt in "$p" "${p#/usr}" "/usr$p"; do
      [[ "$alt" == /usr/usr/* ]] || echo "$alt"
    done
  done
}
declare -A owners=()
# Lines "pkg[:arch][, pkg2[:arch]]: PATH"; diversion lines ("diversion by ...") are skipped.
while IFS= read -r line; do
  [[ "$line" == diversion* ]] && continue
  path=${line##*: }
  pkgs=${line%: *}
  owners[$path]=$(sed -E 's/:[a-z0-9]+(,|$)/\1/g; s/, /\n/g' <<<"$pkgs")
done < <(for lib in "${libs[@]}"; do candidates "$lib"; done | sort -u | xargs dpkg-query -S 2>/dev/null || true)
status=0
packages=()
for lib in "${libs[@]}"; do
  found=""
  while IFS= read -r c; do
    if [[ -n "${owners[$c]:-}" ]]; then found=${owners[$c]}; break; fi
  done < <(candidates "$lib")
  if [[ -z "$found" ]]; then
    echo "runtime-packages.sh: no installed package owns $lib" >&2
    status=1
  fi
  packages+=($found)
done
((status == 0)) || exit 1
printf '%s\n' "${packages[@]}" | sort -u
