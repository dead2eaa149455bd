#!/bin/sh
# Offline checks of the systemd files and the Debian package, run by ctest (systemd/CMakeLists.txt,
# label `cell`). Exit 0 = pass, 1 = fail, 77 = skipped (a tool is missing; the reason is printed).
#
#   check.sh security <unit> <max_exposure>   systemd-analyze security --offline=true, score <= max
#   check.sh verify <unit>                    systemd-analyze verify in a scratch root
#   check.sh sysusers <sysusers.conf> <tmpfiles.conf>   both applied to a scratch root
#   check.sh package <build_dir> <binary...>  cpack -G DEB, then dpkg-deb -c / -I of the .deb
set -u

skip() {
  echo "SKIP: $*"
  exit 77
}
fail() {
  echo "FAIL: $*"
  exit 1
}
need() {
  for tool in "$@"; do
    command -v "$tool" >/dev/null 2>&1 || skip "$tool not found (Debian: apt-get install systemd dpkg-dev)"
  done
}

scratch=""
cleanup() { if [ -n "$scratch" ]; then rm -rf "$scratch"; fi; }
trap cleanup EXIT
make_scratch() { scratch=$(mktemp -d "${TMPDIR:-/tmp}/tribors-check.XXXXXX") || fail "mktemp"; }

what=${1:-}
shift || true
case "$what" in
security)
  unit=$1
  max=$2
  need systemd-analyze
  out=$(systemd-analyze security --offline=true "$unit" 2>&1) || fail "systemd-analyze security failed: $out"
  # Every directive that still costs exposure, then the total.
  echo "$out" | grep '✗' | sed 's/  */ /g'
  score=$(echo "$out" | sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
  [ -n "$score" ] || fail "no exposure score in the output: $out"
  echo "systemd-analyze security --offline=true $(basename "$unit"): exposure $score (limit $max)"
  awk -v s="$score" -v m="$max" 'BEGIN { exit !(s <= m) }' || fail "exposure $score > $max"
  ;;
verify)
  unit=$1
  need systemd-analyze
  # verify needs the unit's dependencies (sysinit.target, ...) and its executables: a scratch root
  # with the host's system units, this unit and stand-ins for /usr/bin/tribors-cell and kill.
  units=/usr/lib/systemd/system
  [ -d "$units" ] || units=/lib/systemd/system
  [ -d "$units" ] || skip "no systemd unit directory on this host"
  make_scratch
  mkdir -p "$scratch/usr/lib/systemd" "$scratch/usr/bin" || fail "mkdir"
  cp -r "$units" "$scratch/usr/lib/systemd/" || fail "copying $units"
  cp "$unit" "$scratch/usr/lib/systemd/system/" || fail "copying $unit"
  for exe in tribors-cell kill; do
    printf '#!/bin/sh\n' >"$scratch/usr/bin/$exe"
    chmod 755 "$scratch/usr/bin/$exe"
  done
  ln -s usr/bin "$scratch/bin"
  name=$(basename "$unit" | sed 's/@\.service$/@check.service/')
  out=$(systemd-analyze verify --root="$scratch" "$name" 2>&1)
  rc=$?
  # verify exits 0 on unknown keys and bad values (it only warns): any output is a failure.
  if [ $rc -ne 0 ] || [ -n "$out" ]; then fail "systemd-analyze verify $name (rc $rc): $out"; fi
  echo "systemd-analyze verify $name: clean"
  ;;
sysusers)
  sysusers=$1
  tmpfiles=$2
  need systemd-sysusers systemd-tmpfiles
  make_scratch
  mkdir -p "$scratch/etc" || fail "mkdir"
  systemd-sysusers --root="$scratch" "$sysusers" || fail "systemd-sysusers $sysusers"
  grep -q '^tribors:x:[0-9]*:[0-9]*:tribors cell service:/var/lib/tribors:' "$scratch/etc/passwd" ||
    fail "no tribors user in $scratch/etc/passwd: $(cat "$scratch/etc/passwd")"
  grep -q '^tribors:x:' "$scratch/etc/group" || fail "no tribors group"
  systemd-tmpfiles --root="$scratch" --create "$tmpfiles" || fail "systemd-tmpfiles $tmpfiles"
  uid=$(sed -n 's/^tribors:x:\([0-9]*\):.*/\1/p' "$scratch/etc/passwd")
  for spec in "etc/tribors 755 0" "var/lib/tribors 750 $uid" "var/log/tribors 750 $uid"; do
    # shellcheck disable=SC2086 # split "path mode uid"
    set -- $spec
    [ -d "$scratch/$1" ] || fail "/$1 not created"
    got=$(stat -c '%a %u' "$scratch/$1")
    # Ownership needs root (chown); as another user only the mode is checked.
    if [ "$(id -u)" -eq 0 ]; then want="$2 $3"; else want="$2 ${got#* }"; fi
    [ "$got" = "$want" ] || fail "/$1: mode/uid $got, expected $want"
    echo "/$1: mode $2, uid ${got#* } ok"
  done
  ;;
package)
  build=$1
  shift
  need cpack dpkg-deb dpkg-shlibdeps
  for binary in "$@"; do
    [ -x "$binary" ] || skip "$binary is not built (cpack packages what is built: build it first)"
  done
  make_scratch
  (cd "$build" && cpack -G DEB -B "$scratch" >"$scratch/cpack.log" 2>&1) ||
    fail "cpack -G DEB: $(cat "$scratch/cpack.log")"
  deb=$(ls "$scratch"/*.deb 2>/dev/null | head -n 1)
  [ -n "$deb" ] || fail "no .deb in $scratch: $(cat "$scratch/cpack.log")"
  echo "built $(basename "$deb") ($(du -k "$deb" | cut -f1) KiB)"
  list=$(dpkg-deb -c "$deb") || fail "dpkg-deb -c"
  echo "$list" | awk '{print $1, $6}'
  for f in ./usr/bin/tribors-cell ./usr/bin/tribors \
    ./usr/lib/systemd/system/tribors-cell@.service ./usr/lib/sysusers.d/tribors.conf \
    ./usr/lib/tmpfiles.d/tribors.conf ./usr/lib/udev/rules.d/90-tribors-gpio.rules \
    ./usr/share/doc/tribors/systemd-README.md; do
    echo "$list" | grep -q " $f\$" || fail "$f missing from the package"
  done
  echo "$list" | grep -q ' ./usr/share/tribors/examples/.*\.toml$' || fail "no example config"
  info=$(dpkg-deb -I "$deb") || fail "dpkg-deb -I"
  echo "$info"
  echo "$info" | grep -q '^ Depends:.*libgpiod' || fail "Depends lacks libgpiod (dpkg-shlibdeps)"
  for script in postinst prerm postrm; do
    echo "$info" | grep -q " $script" || fail "no $script in the control archive"
  done
  ;;
*)
  fail "usage: check.sh security|verify|sysusers|package ..."
  ;;
esac
exit 0
