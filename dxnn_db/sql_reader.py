"""The read-only role `dxnn sql` runs statements as on PostgreSQL (migration 0008 installs it;
`dxnn db upgrade` by a superuser installs it on a database an ordinary role made, and brings an
earlier set-up up to date).

- `dxnn_reader`: NOLOGIN, not a superuser, member of no role, granted only SELECT on dxnn's own
  tables and views in the database's schema (by name: store/schema.py) and on the job queue's
  tables (schema dxnn_queue), never on other tables of the schema. Roles belong to the whole
  server: one role serves every dxnn database on it.
- `dxnn_sql_rows(statement)`: a STABLE SECURITY DEFINER function owned by dxnn_reader returning
  the statement's rows. The server runs a STABLE function's statements read-only (a plain query,
  nothing else) and forbids changing `role` or `session_authorization` inside a SECURITY DEFINER
  function, even from SQL the statement runs in turn: the statement cannot become the caller.
  Only the tables' owner may call it (and grant that to other roles): it reads every dxnn table,
  so PUBLIC may not.

Only a superuser can make a role and give it a function; for anyone else this does nothing and
`dxnn sql` says what is missing. Installing is idempotent: run after every upgrade to head, it
grants the tables and views later migrations made, and narrows what an earlier set-up granted
(SELECT on all tables of the schema, and on those made later; EXECUTE for PUBLIC).
"""

from __future__ import annotations

from sqlalchemy import Connection

from .store.schema import SCHEMA_TABLES, SCHEMA_VIEWS, VERSION_TABLE

ROLE = "dxnn_reader"
FUNCTION = "dxnn_sql_rows"
# What the reader may read in the database's schema: dxnn's own relations, nothing else there.
READABLE = sorted(SCHEMA_TABLES | SCHEMA_VIEWS | {VERSION_TABLE})
_READABLE_ARRAY = "ARRAY[" + ", ".join(f"'{name}'" for name in READABLE) + "]"

# Every name is the server's: the schema the tables are in (current_schema) and their owner.
SETUP = f"""
DO $setup$
DECLARE
    here text := quote_ident(current_schema());
    owner text := (SELECT quote_ident(tableowner) FROM pg_tables
                    WHERE schemaname = current_schema() AND tablename = '{VERSION_TABLE}');
    relation text;
BEGIN
    BEGIN
        CREATE ROLE {ROLE} NOLOGIN NOSUPERUSER NOCREATEDB NOCREATEROLE NOINHERIT NOREPLICATION
            NOBYPASSRLS;
    EXCEPTION WHEN duplicate_object OR unique_violation THEN
        NULL;  -- made by another dxnn database on this server (or at the same moment)
    END;
    EXECUTE format('GRANT USAGE ON SCHEMA %s TO {ROLE}', here);
    -- An earlier set-up granted every table of the schema, and those made later: taken back.
    EXECUTE format('REVOKE ALL ON ALL TABLES IN SCHEMA %s FROM {ROLE}', here);
    EXECUTE format('ALTER DEFAULT PRIVILEGES IN SCHEMA %s REVOKE ALL ON TABLES FROM {ROLE}', here);
    IF owner IS NOT NULL THEN
        EXECUTE format('ALTER DEFAULT PRIVILEGES FOR ROLE %s IN SCHEMA %s '
                       'REVOKE ALL ON TABLES FROM {ROLE}', owner, here);
    END IF;
    FOREACH relation IN ARRAY {_READABLE_ARRAY} LOOP
        IF to_regclass(here || '.' || quote_ident(relation)) IS NOT NULL THEN
            EXECUTE format('GRANT SELECT ON %s.%I TO {ROLE}', here, relation);
        END IF;
    END LOOP;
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
    -- A new function may be called by PUBLIC: by any role that can connect, reading every dxnn
    -- table through it. Only the tables' owner may, and may let others (docs/queries.md).
    EXECUTE format('REVOKE ALL ON FUNCTION %s.{FUNCTION}(text) FROM PUBLIC', here);
    IF owner IS NOT NULL THEN
        EXECUTE format('GRANT EXECUTE ON FUNCTION %s.{FUNCTION}(text) TO %s WITH GRANT OPTION',
                       here, owner);
    END IF;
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

# What an earlier set-up (or a hand-made grant) lets through the function beyond dxnn's rows, in
# words, or NULL: any role may call it (PUBLIC's EXECUTE; no ACL at all is the default, which
# includes it), or the reader may read a relation of the schema that is not dxnn's, now or by
# default privileges.
WIDENED = f"""
SELECT COALESCE(
    CASE WHEN p.proacl IS NULL OR EXISTS (SELECT 1 FROM aclexplode(p.proacl) a
                                           WHERE a.grantee = 0 AND a.privilege_type = 'EXECUTE')
         THEN 'every role may call {FUNCTION}' END,
    (SELECT '{ROLE} may read ' || c.relname || ', which is not dxnn''s'
       FROM pg_class c, aclexplode(c.relacl) a
      WHERE c.relnamespace = p.pronamespace AND a.grantee = r.oid
        AND c.relname <> ALL({_READABLE_ARRAY})
      ORDER BY c.relname LIMIT 1),
    (SELECT '{ROLE} is granted the tables made later in its schema'
       FROM pg_default_acl d, aclexplode(d.defaclacl) a
      WHERE d.defaclnamespace = p.pronamespace AND a.grantee = r.oid LIMIT 1))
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


def widened(connection: Connection) -> str | None:
    """What lets more than dxnn's rows through the function (an earlier set-up's grants), or
    None."""
    return connection.exec_driver_sql(WIDENED).scalar()


def may_call(connection: Connection) -> bool | None:
    """May the connected role call the function (the tables' owner, a superuser, or a role it was
    granted to)? None when there is no function."""
    return connection.exec_driver_sql(
        "SELECT has_function_privilege(f, 'EXECUTE') FROM to_regprocedure("
        f"quote_ident(current_schema()) || '.{FUNCTION}(text)') AS f WHERE f IS NOT NULL"
    ).scalar()


def revision(connection: Connection) -> str | None:
    """The schema's revision read through the function: for a role granted only it."""
    return connection.exec_driver_sql(
        f"SELECT * FROM {FUNCTION}('SELECT version_num::text FROM {VERSION_TABLE}') AS r(v text)"
    ).scalar()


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
