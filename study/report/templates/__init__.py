"""Package data: the report's jinja2 templates and stylesheet (a package, so that wheels ship them)."""
