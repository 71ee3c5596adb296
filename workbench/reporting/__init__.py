"""Reports: figures (matplotlib), HTML (jinja2) and PDF."""
