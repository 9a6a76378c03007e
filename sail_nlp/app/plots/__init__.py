"""Figures of sail_nlp (the only package that imports matplotlib)."""

from sail_nlp.app.plots.paper import (
    plot_benchmark_scaling,
    plot_coordinates,
    plot_family_flight_time,
    plot_sweep_flight_time,
    plot_sweep_heatmap,
    plot_trajectories_3d,
    plot_trajectory_panels,
    plot_velocity_components,
    plot_velocity_profiles,
    plot_verification_3d,
    plot_verification_residuals,
    spherical_velocity,
)

__all__ = [
    "plot_benchmark_scaling",
    "plot_coordinates",
    "plot_family_flight_time",
    "plot_sweep_flight_time",
    "plot_sweep_heatmap",
    "plot_trajectories_3d",
    "plot_trajectory_panels",
    "plot_velocity_components",
    "plot_velocity_profiles",
    "plot_verification_3d",
    "plot_verification_residuals",
    "spherical_velocity",
]
