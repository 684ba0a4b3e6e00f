# shellcheck shell=bash
# Runtime environment for the drillstring_vibration repo.
#
#   source .venv/bin/activate      # (optional: env.sh finds .venv by itself)
#   source tools/env.sh
#   source install/setup.bash      # after `make build`
#
# This file activates nothing; it only exports variables.  It is safe to source
# from a shell running with `set -euo pipefail` and safe to source repeatedly.
#
# Knobs (set them before sourcing):
#   DRILLSTRING_DDS_PROFILE  unset      -> use config/fastdds_loopback.xml (loopback only)
#                            /path.xml  -> use your own Fast DDS profile (e.g. rig network)
#                            ""(empty)  -> no profile from this repo: Fast DDS defaults
#                                          (multicast discovery on every interface)
#   ROS_DOMAIN_ID            kept if set; otherwise a pseudo-random value in 1..100
#   DRILLSTRING_RMW          RMW implementation (default rmw_fastrtps_cpp; the profile is
#                            Fast DDS specific)

# --- locate the repository (bash: BASH_SOURCE, zsh: %x) -----------------------------------
if [ -n "${BASH_SOURCE:-}" ]; then
    _ds_env_file="${BASH_SOURCE[0]}"
elif [ -n "${ZSH_VERSION:-}" ]; then
    # shellcheck disable=SC2296
    _ds_env_file="${(%):-%x}"
else
    _ds_env_file="${0}"
fi
DRILLSTRING_ROOT="$(cd "$(dirname "${_ds_env_file}")/.." && pwd)"
export DRILLSTRING_ROOT
unset _ds_env_file

# --- Python prefix holding the ROS wheels (share/ament_index) -----------------------------
if [ -n "${VIRTUAL_ENV:-}" ] && [ -d "${VIRTUAL_ENV}/share/ament_index" ]; then
    _ds_prefix="${VIRTUAL_ENV}"
elif [ -d "${DRILLSTRING_ROOT}/.venv" ]; then
    _ds_prefix="${DRILLSTRING_ROOT}/.venv"
else
    _ds_prefix="${VIRTUAL_ENV:-}"
fi
if [ -n "${_ds_prefix}" ]; then
    case ":${AMENT_PREFIX_PATH:-}:" in
        *":${_ds_prefix}:"*) ;;
        *) export AMENT_PREFIX_PATH="${_ds_prefix}${AMENT_PREFIX_PATH:+:${AMENT_PREFIX_PATH}}" ;;
    esac
fi
unset _ds_prefix

# --- middleware -------------------------------------------------------------------------
export RMW_IMPLEMENTATION="${DRILLSTRING_RMW:-rmw_fastrtps_cpp}"

_ds_default_profile="${DRILLSTRING_ROOT}/config/fastdds_loopback.xml"
if [ -z "${DRILLSTRING_DDS_PROFILE+set}" ]; then
    _ds_profile="${_ds_default_profile}"
else
    _ds_profile="${DRILLSTRING_DDS_PROFILE}"
fi

if [ -n "${_ds_profile}" ]; then
    if [ ! -f "${_ds_profile}" ]; then
        echo "tools/env.sh: warning: Fast DDS profile '${_ds_profile}' does not exist" >&2
    fi
    export FASTRTPS_DEFAULT_PROFILES_FILE="${_ds_profile}"   # Fast DDS 2.x name
    export FASTDDS_DEFAULT_PROFILES_FILE="${_ds_profile}"    # newer name, same meaning
else
    # Opted out: drop only what this script (or an earlier sourcing) set.
    if [ "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" = "${_ds_default_profile}" ]; then
        unset FASTRTPS_DEFAULT_PROFILES_FILE
    fi
    if [ "${FASTDDS_DEFAULT_PROFILES_FILE:-}" = "${_ds_default_profile}" ]; then
        unset FASTDDS_DEFAULT_PROFILES_FILE
    fi
fi

if [ "${_ds_profile}" = "${_ds_default_profile}" ]; then
    # With the loopback profile, the profile alone keeps all traffic on 127.0.0.1.
    # Do NOT use ROS_LOCALHOST_ONLY=1 or ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST here:
    # rmw_fastrtps_cpp (Jazzy) then replaces the profile's transports with its own and
    # opens UDP sockets on 0.0.0.0 and on the host's other addresses (verified with
    # `ss -uanp`); it only *filters* which peers it talks to.  SYSTEM_DEFAULT tells the
    # rmw to leave the participant configuration from the XML profile alone.
    unset ROS_LOCALHOST_ONLY
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
fi
export DRILLSTRING_ACTIVE_DDS_PROFILE="${_ds_profile}"
unset _ds_profile _ds_default_profile

# --- DDS domain: a fresh one per shell unless the user chose one -------------------------
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    # 1..100: all valid on Linux (the RTPS port formula allows 0..232).
    ROS_DOMAIN_ID=$(( ( $$ * 7919 + $(date +%s) + ${RANDOM:-0} ) % 100 + 1 ))
    export ROS_DOMAIN_ID
else
    export ROS_DOMAIN_ID
fi
