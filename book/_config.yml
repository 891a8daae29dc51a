# The femurbook web book (Jupyter Book 1.x). Build it with `python -m femurbook book`
# (which writes _toc.yml from the chapter files and runs `jupyter-book build`), then open
# book/_build/html/index.html. Nothing here is fetched from the web at build or read time.
title: "femurbook: structural optimisation of the femur"
author: the femurbook authors
copyright: "2026"
only_build_toc_files: true
exclude_patterns: [_build, _ext, "*.ipynb", "**.ipynb_checkpoints", README.md]

execute:
  execute_notebooks: cache   # every chapter runs once per build (the build command clears the cache first;
                             # a retry after a stalled chapter reuses the chapters that finished)
  timeout: 900               # s per cell, as under pytest (pyproject.toml): chapter 6 doing its run fits
  allow_errors: false
  run_in_temp: false         # chapters run in book/, as under pytest
  stderr_output: show

parse:
  myst_enable_extensions: [colon_fence, dollarmath, amsmath, linkify, substitution, tasklist]

bibtex_bibfiles:
  - references.bib

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: jupyterlab
  thebe: false

sphinx:
  local_extensions:
    femurbook_book: _ext
  config:
    nb_execution_raise_on_error: true   # a cell that raises fails the build
    nb_execution_show_tb: true          # ... and its traceback is in the log
    nb_ipywidgets_js: {}                # no widget manager from the web: widgets become figures
    nb_render_markdown_format: myst     # Markdown a cell displays is MyST (tables, math), not bare CommonMark
    mathjax_path: mathjax/tex-chtml.js  # served from _static (copied by _ext/femurbook_book.py)
    bibtex_reference_style: femurbook   # author-year in round brackets (_ext/femurbook_book.py)
    bibtex_default_style: plain
    html_context:
      default_mode: light               # the theme's colour mode (left empty, its script logs an error)
