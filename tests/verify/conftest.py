"""Verifier tests: pytester for the plugin test.

``pytest_plugins`` may only be set in the top-level conftest, so the plugin is loaded here
when pytest configures.
"""


def pytest_configure(config):
    if not config.pluginmanager.has_plugin("pytester"):
        config.pluginmanager.import_plugin("pytester")
