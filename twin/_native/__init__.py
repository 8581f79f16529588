"""C kernels of the twin (built by pip install; see setup.py and twin/native.py)."""
