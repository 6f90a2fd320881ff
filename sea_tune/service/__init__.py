"""Layer 8, the tuning service (``sea-tune serve``, the ``serve`` extra): HTTP API, SQLite job store, web page.

It stands beside :mod:`sea_tune.cli` and uses the library's API and
:mod:`sea_tune.report`, never the command line's internals. FastAPI and
uvicorn are imported only here, so the core install never loads them.
"""
