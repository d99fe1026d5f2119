"""Problems: function spaces, functions, forms, solve() and outputs of each physics."""
