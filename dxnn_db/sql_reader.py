"""The read-only role `dxnn sql` runs statements as on PostgreSQL (migration 0008 installs it;
`dxnn db upgrade` by a superuser installs it on a database an ordinary role made).

- `dxnn_reader`: NOLOGIN, not a superuser, member of no role, granted only SELECT on the tables and
  views of the database's schema (and, by default privileges, on those made later by their
  owner) and on the job queue's tables (schema dxnn_queue). Roles belong to the whole server:
  one role serves every dxnn database on it.
- `dxnn_sql_rows(statement)`: a STABLE SECURITY DEFINER function owned by dxnn_reader returning
  the statement's rows. The server runs a STABLE function's statements read-only (a plain query,
  nothing else) and forbids changing `role` or `session_authorization` inside a SECURITY DEFINER
  function, even from SQL the statement runs in turn: the statement cannot become the caller.

Only a superuser can make a role and give it a function; for anyone else this does nothing and
`dxnn sql` says what is missing.
"""

from __future__ import annotations

from sqlalchemy import Connection

ROLE = "dxnn_reader"
FUNCTION = "dxnn_sql_rows"

# Every name is the server's: the schema the tables are in (current_schema) and their owner.
SETUP = f"""
DO $setup$
DECLARE
    here text := quote_ident(current_schema());
    owner text := (SELECT quote_ident(tableowner) FROM pg_tables
                    WHERE schemaname = current_schema() AND tablename = 'dxnn_alembic_version');
BEGIN
    BEGIN
        CREATE ROLE {ROLE} NOLOGIN NOSUPERUSER NOCREATEDB NOCREATEROLE NOINHERIT NOREPLICATION
            NOBYPASSRLS;
    EXCEPTION WHEN duplicate_object OR unique_violation THEN
        NULL;  -- made by another dxnn database on this server (or at the same moment)
    END;
    EXECUTE format('GRANT USAGE ON SCHEMA %s TO {ROLE}', here);
    EXECUTE format('GRANT SELECT ON ALL TABLES IN SCHEMA %s TO {ROLE}', here);
    EXECUTE format('ALTER DEFAULT PRIVILEGES IN SCHEMA %s GRANT SELECT ON TABLES TO {ROLE}', here);
    IF owner IS NOT NULL THEN
        EXECUTE format('ALTER DEFAULT PRIVILEGES FOR ROLE %s IN SCHEMA %s '
                       'GRANT SELECT ON TABLES TO {ROLE}', owner, here);
    END IF;
    IF to_regnamespace('dxnn_queue') IS NOT NULL THEN  -- the job queue's rows (migration 0007)
        GRANT USAGE ON SCHEMA dxnn_queue TO {ROLE};
        GRANT SELECT ON ALL TABLES IN SCHEMA dxnn_queue TO {ROLE};
    END IF;
    EXECUTE format($f$
        CREATE OR REPLACE FUNCTION %s.{FUNCTION}(statement text) RETURNS SETOF record
        LANGUAGE plpgsql STABLE SECURITY DEFINER AS $body$
        BEGIN
            RETURN QUERY EXECUTE statement;
        END
        $body$ $f$, here);
    EXECUTE format('ALTER FUNCTION %s.{FUNCTION}(text) OWNER TO {ROLE}', here);
END
$setup$
"""

DROP = f"""
DO $drop$
DECLARE
    here text := quote_ident(current_schema());
BEGIN
    EXECUTE format('DROP FUNCTION IF EXISTS %s.{FUNCTION}(text)', here);
    IF EXISTS (SELECT 1 FROM pg_roles WHERE rolname = '{ROLE}') THEN
        EXECUTE format('ALTER DEFAULT PRIVILEGES IN SCHEMA %s REVOKE SELECT ON TABLES FROM {ROLE}',
                       here);
        EXECUTE format('REVOKE SELECT ON ALL TABLES IN SCHEMA %s FROM {ROLE}', here);
        EXECUTE format('REVOKE USAGE ON SCHEMA %s FROM {ROLE}', here);
        IF to_regnamespace('dxnn_queue') IS NOT NULL THEN
            REVOKE SELECT ON ALL TABLES IN SCHEMA dxnn_queue FROM {ROLE};
            REVOKE USAGE ON SCHEMA dxnn_queue FROM {ROLE};
        END IF;
    END IF;
END
$drop$
"""

# True when the function exists, is owned by dxnn_reader, and that role is no more than a reader:
# a superuser, a role that can log in (its sessions could be signalled) or a member of another
# role (pg_signal_backend, pg_write_server_files, …) is not.
CHECK = f"""
SELECT r.rolname = '{ROLE}' AND p.prosecdef AND p.provolatile <> 'v'
       AND NOT (r.rolsuper OR r.rolcanlogin OR r.rolcreaterole OR r.rolcreatedb
                OR r.rolreplication OR r.rolbypassrls)
       AND NOT EXISTS (SELECT 1 FROM pg_auth_members m WHERE m.member = r.oid)
  FROM pg_proc p JOIN pg_roles r ON r.oid = p.proowner
 WHERE p.oid = to_regprocedure(quote_ident(current_schema()) || '.{FUNCTION}(text)')
"""


def is_superuser(connection: Connection) -> bool:
    return bool(
        connection.exec_driver_sql(
            "SELECT rolsuper FROM pg_roles WHERE rolname = current_user"
        ).scalar()
    )


def installed(connection: Connection) -> bool:
    return bool(connection.exec_driver_sql(CHECK).scalar())


def install(connection: Connection) -> bool:
    """Make the role and its function if the connected role may (a superuser); True if done."""
    if connection.dialect.name != "postgresql" or not is_superuser(connection):
        return False
    # Several commands and '%' in one string: sent as it is, never prepared.
    connection.connection.driver_connection.execute(SETUP, prepare=False)
    return True


def uninstall(connection: Connection) -> None:
    if connection.dialect.name == "postgresql":
        connection.connection.driver_connection.execute(DROP, prepare=False)
