"""Pure numerical core: model, wind, inputs, integration, optimisers, fitness (no ROS import)."""
