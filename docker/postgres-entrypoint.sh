#!/bin/sh
# First start: create the cluster, the role and the database from POSTGRES_USER,
# POSTGRES_PASSWORD and POSTGRES_DB (as the official image does); then run the server.
set -eu
: "${POSTGRES_USER:=droneroute}" "${POSTGRES_PASSWORD:=droneroute}" "${POSTGRES_DB:=droneroute}"
if [ ! -s "$PGDATA/PG_VERSION" ]; then
    pwfile=$(mktemp)
    printf '%s\n' "$POSTGRES_PASSWORD" >"$pwfile"
    initdb -D "$PGDATA" -U "$POSTGRES_USER" --pwfile="$pwfile" -A scram-sha-256 >/dev/null
    rm -f "$pwfile"
    echo "host all all all scram-sha-256" >>"$PGDATA/pg_hba.conf"
    # A socket-only server for the set-up: no TCP port (the host's may be taken).
    pg_ctl -D "$PGDATA" -o "-c listen_addresses='' -c unix_socket_directories=/run/postgresql" \
        -w start >/dev/null
    PGPASSWORD="$POSTGRES_PASSWORD" psql -q -h /run/postgresql -U "$POSTGRES_USER" -d postgres \
        -c "CREATE DATABASE \"$POSTGRES_DB\" OWNER \"$POSTGRES_USER\"" 2>/dev/null || true
    pg_ctl -D "$PGDATA" -m fast -w stop >/dev/null
    echo "postgres-entrypoint: initialised $PGDATA (database $POSTGRES_DB)"
fi
exec postgres -D "$PGDATA" -c listen_addresses='*' "$@"  # later -c options win
