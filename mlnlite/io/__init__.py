"""Reading and writing Alchemy files: ``.mln`` models, ``.db`` evidence."""

from mlnlite.io.db_reader import Database, parse_db, parse_dbs, read_db, read_dbs
from mlnlite.io.mln_reader import parse_mln, read_mln

__all__ = ["Database", "parse_db", "parse_dbs", "parse_mln", "read_db", "read_dbs", "read_mln"]
