title: "elsa-hitl: offline HITL-RL for ELSA prosthesis tuning"
author: elsa-hitl contributors
copyright: "2026"
only_build_toc_files: true
exclude_patterns: [_build, "**.ipynb_checkpoints"]

execute:
  execute_notebooks: "off"   # the book renders the notebooks DVC executed; it never re-runs them

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  use_download_button: false
  home_page_in_navbar: true
  extra_footer: "Default data: a SIMULATED participant, not the thesis's private ELSA recordings."

launch_buttons:
  notebook_interface: ""
  binderhub_url: ""
  colab_url: ""
  thebe: false

sphinx:
  extra_extensions:
    - sphinx-mathjax-offline
  local_extensions:
    elsa_book: _ext/           # drops a script Jupyter Book 1 includes twice (console error)
  recursive_update: true       # merge html_context below into Jupyter Book's own
  config:
    html_context:
      default_mode: light      # an explicit mode: no "invalid theme mode" console error
    html_show_copyright: false
    html_show_sphinx: false
    nb_merge_streams: true
    nb_render_markdown_format: myst   # Markdown outputs (display(Markdown(...))) get the book's MyST, math included
    suppress_warnings: ["mystnb.unknown_mime_type"]
