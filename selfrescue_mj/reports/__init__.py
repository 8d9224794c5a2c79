"""The pages under docs/, written from the experiments' results."""
