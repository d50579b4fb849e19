<!-- Included by include_ref.xml: a material and a mesh, declared once with ids. -->
<scene version="3.0.0">
    <bsdf type="roughplastic" id="plastic">
        <texture type="bitmap" name="diffuse_reflectance">
            <string name="filename" value="textures/plastic_albedo.png"/>
        </texture>
    </bsdf>
    <shape type="obj" id="tetra">
        <string name="filename" value="meshes/tetra.obj"/>
        <transform name="to_world">
            <scale value="0.8"/>
            <translate y="0.01"/>
        </transform>
        <ref id="plastic"/>
    </shape>
</scene>
