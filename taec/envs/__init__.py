"""Driving scenarios on highway-env: routes, reward, bird's-eye view, fast road."""
