"""The notebooks of pbpf_lab, shipped inside the package as ``pbpf_lab.notebooks``.

``pbpf-lab lab`` copies them into a working folder and opens JupyterLab there; a student's
edited copy is never overwritten. (This file makes the folder a package, which setuptools'
editable installs need to map ``pbpf_lab.notebooks`` onto it.)
"""
