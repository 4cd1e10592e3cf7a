# Jupyter Book 1.x configuration of the minigps book (build: python book/build_html.py).
# The notebooks are stored executed (book/execute.py); the book build never runs them.
title: "minigps: guided policy search, one piece at a time"
author: "the minigps authors"
copyright: "2026"
only_build_toc_files: true
exclude_patterns: [_build, _mathjax_static, "**.ipynb_checkpoints", "*.py", "README*"]

execute:
  execute_notebooks: "off"

parse:
  myst_enable_extensions: [amsmath, dollarmath, colon_fence]

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  use_multitoc_numbering: false
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: "classic"
  binderhub_url: ""
  colab_url: ""
  thebe: false

sphinx:
  config:
    html_show_copyright: false
    # MathJax 3 ships with the book, so the maths renders offline: book/build_html.py stages it
    # from the django-static-mathjax package into _mathjax_static/mathjax/, which the build
    # copies to _static/mathjax/; a relative mathjax_path is taken relative to _static/. MyST
    # adds the mathjax3_config options it needs.
    html_static_path: [_mathjax_static]
    mathjax_path: mathjax/tex-chtml.js
    # "$$...$$" inside a paragraph (text on the lines before and after it) is display maths, as
    # in JupyterLab; without this MyST reads it as "$" + inline maths and garbles the rest of the
    # paragraph (seen in chapters 03-09). Jupyter Book 1 ignores this key under parse:.
    myst_dmath_double_inline: true
