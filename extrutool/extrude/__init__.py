"""Apply: an extrusion map and a mesh (or glTF asset) in, an extruded glTF asset out."""
