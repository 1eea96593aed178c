#!/usr/bin/env bash
# Builds the uav-swarm image with no registry: `FROM scratch` plus a root filesystem staged
# from this machine (the release `launch` binary, stripped, the shared libraries `ldd` lists
# and the dynamic loader). Every staged file gets the same owner, mode and timestamp, so the
# same binary always gives the same image layer.
#
#   docker/build-offline.sh                 # builds target/release/launch if needed, tags uav-swarm:local
#   SWARM_IMAGE=uav-swarm:dev docker/build-offline.sh
#   SWARM_LAUNCH_BIN=/path/to/launch docker/build-offline.sh   # use this binary, build nothing
set -euo pipefail

repo="$(cd "$(dirname "$0")/.." && pwd)"
image="${SWARM_IMAGE:-uav-swarm:local}"
stage="${SWARM_STAGE_DIR:-$repo/target/docker-offline}"
epoch="${SOURCE_DATE_EPOCH:-0}"

die() { echo "error: $*" >&2; exit 2; }

command -v docker >/dev/null || die "docker is not installed"
docker info >/dev/null 2>&1 || die "no Docker engine answers (is dockerd running, and may this user use it?)"
for tool in ldd strip sha256sum; do
    command -v "$tool" >/dev/null || die "$tool is missing (install binutils / libc-bin)"
done

bin="${SWARM_LAUNCH_BIN:-}"
if [[ -z "$bin" ]]; then
    echo "== cargo build --release -p swarm-launch"
    (cd "$repo" && cargo build --release --locked -p swarm-launch)
    bin="$repo/target/release/launch"
fi
[[ -x "$bin" ]] || die "$bin is not an executable (set SWARM_LAUNCH_BIN or build with cargo build --release -p swarm-launch)"

echo "== staging $bin into $stage/rootfs"
# The staging folder is emptied first: refuse one this script did not make.
if [[ -d "$stage" && ! -e "$stage/.swarm-stage" && -n "$(ls -A "$stage")" ]]; then
    die "$stage is not empty and was not made by this script: choose another SWARM_STAGE_DIR"
fi
rm -rf "$stage"
mkdir -p "$stage/rootfs/usr/local/bin" "$stage/rootfs/tmp"
touch "$stage/.swarm-stage"
chmod 1777 "$stage/rootfs/tmp"
strip --strip-debug -o "$stage/rootfs/usr/local/bin/launch" "$bin"

# Every library the binary loads, at the path the loader will look for it; symlinks are
# resolved (cp -L), so the image holds the real files under the names the binary asks for.
libs="$(ldd "$bin")" || die "ldd $bin failed: is it a dynamically linked ELF binary for this machine?"
if grep -q "not found" <<<"$libs"; then
    die "ldd cannot resolve every library of $bin:"$'\n'"$libs"
fi
while read -r path; do
    mkdir -p "$stage/rootfs$(dirname "$path")"
    cp -L "$path" "$stage/rootfs$path"
done < <(awk '/=> \// { print $3 } /^[ \t]*\/[^ ]+ \(/ { print $1 }' <<<"$libs" | sort -u)

cp "$repo/docker/Dockerfile.offline" "$stage/Dockerfile"
find "$stage/rootfs" -type d -exec chmod 755 {} +
find "$stage/rootfs" -type f -exec chmod 644 {} +
chmod 755 "$stage/rootfs/usr/local/bin/launch" "$stage"/rootfs/lib*/ld-linux*
chmod 1777 "$stage/rootfs/tmp"
find "$stage" -exec touch -h -d "@$epoch" {} +

sha="$(sha256sum "$bin" | cut -d' ' -f1)"
echo "== docker build -t $image (FROM scratch: nothing is pulled)"
previous="$(docker image inspect -f '{{.Id}}' "$image" 2>/dev/null || true)"
docker build --quiet --label "org.swarm.launch-sha256=$sha" -t "$image" "$stage" >/dev/null
# The image this one replaces would stay behind untagged; remove it unless a container uses it.
if [[ -n "$previous" && "$previous" != "$(docker image inspect -f '{{.Id}}' "$image")" ]]; then
    docker image rm "$previous" >/dev/null 2>&1 || true
fi
size="$(docker image inspect -f '{{.Size}}' "$image")"
echo "built $image: $(awk -v s="$size" 'BEGIN { printf "%.1f MB", s / 1e6 }'), layer $(docker image inspect -f '{{index .RootFS.Layers 0}}' "$image")"
