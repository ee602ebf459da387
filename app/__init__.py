"""The dashboard's HTTP backend (FastAPI): `app.main.create_app` assembles it, `app.server.run` serves it.

The web layer is thin: routers validate and translate, services compute through `mocdqn`.
"""
