"""Layer 4, the tables: the one host boundary and the files a sweep writes.

``results`` (device arrays -> pandas DataFrames), ``columns`` (every result column with its unit
and meaning, generated from the push axes), ``cells`` (the cells table: its counts and sums,
reduced on the device), ``saved`` (a saved sweep folder, checked before it is read), ``lock``
(the output folder's lock).
"""
