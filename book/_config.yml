# The mergelab lessons as a static site (Jupyter Book 1.x, built by Sphinx; the build fetches nothing
# from the internet but the widgets' JavaScript, from the npm registry once: book/widget-js). From
# the repository root:
#
#   MERGELAB_FAST=1 jupyter-book build . --config book/_config.yml --toc book/_toc.yml \
#       --path-output book --all --warningiserror --nitpick --keep-going
#
# after `bash book/widget-js`, or simply `bash book/build`. The site lands in book/_build/html/.
title: "mergelab: human-aligned safe RL for on-ramp merging"
author: "mergelab contributors"
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [_build, "**/_build", .venv, "**.ipynb_checkpoints", "lessons/solutions", tests, data/results, data/risk]

execute:
  # each notebook is run once and its outputs cached (book/_build/.jupyter_cache); a notebook is
  # run again only when its code changes
  execute_notebooks: cache
  timeout: 900
  allow_errors: false
  stderr_output: show
  run_in_temp: false

parse:
  myst_enable_extensions: [colon_fence, dollarmath, amsmath]

html:
  use_edit_page_button: false
  use_repository_button: false
  use_issues_button: false
  home_page_in_navbar: true
  comments:
    hypothesis: false
    utterances: false

launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: ""
  jupyterhub_url: ""
  thebe: false
  colab_url: ""
  deepnote_url: ""

repository:
  url: ""
  path_to_book: ""

latex:
  use_jupyterbook_latex: false

sphinx:
  # MathJax served from the site itself (a copy shipped in the pip package), so that the equations
  # render without the internet too
  extra_extensions: [sphinx-mathjax-offline]
  config:
    mathjax_path: mathjax/tex-chtml.js
    # the lessons' widgets drawn from the state saved when the lessons ran, by JavaScript served from
    # the site too (_static/jupyter-widgets/, fetched by book/widget-js, which book/build runs) instead
    # of require.js and the embed bundle from public CDNs; widgets-mathjax.js (book/_static/) lets the
    # widgets' labels typeset with the MathJax 3 above
    html_static_path: [book/_build/widget-js, book/_static]
    nb_ipywidgets_js:
      widgets-mathjax.js: {}
      jupyter-widgets/embed.js: {}
    # nothing from the internet at build time: no inventories, no remote images
    intersphinx_mapping: {}
    # `## Scenario` is addressable as modelling.md#scenario, for links between pages
    myst_heading_anchors: 3
    # the paper's arXiv page is the only external link; links are not checked at build time
    nitpicky: true
    suppress_warnings: ["myst.strikethrough"]
    html_show_sourcelink: false
